"""The seed ranges the training and evaluation scripts take: "101-103" or "7"."""


def seeds_of(text):
    """The seeds of "A-B" (both ends included) or "A"; ValueError naming the text otherwise."""
    lo, _, hi = text.partition("-")
    try:
        first, last = int(lo), int(hi or lo)
    except ValueError:
        raise ValueError(f"seeds '{text}': expected A or A-B, whole numbers") from None
    if last < first:
        raise ValueError(f"seeds '{text}': the range ends before it starts")
    return list(range(first, last + 1))
