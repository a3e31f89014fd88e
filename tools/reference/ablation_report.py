"""The ablation campaign's table and figures from its ledger (ablation_campaign.py report): per row,
the mean and sample standard deviation over its finished seeds of mean AP (against true boxes and
against labels), AP per class and the raw-scale calibration per class; the paired differences
between rows over the seeds both finished, with a two-sided 95% Student t interval; and per row a
reliability diagram against true boxes (the paper's Fig. 4 analogue), each class's observed CDF of
the truths' standard scores under the predicted Laplace corners against the expected, averaged over
the row's seeds."""

import json
import math
import os

CLASSES = ("vehicle", "bike", "pedestrian")
TRUTHS = (("against_true_boxes", "true boxes"), ("against_labels", "labels"))
# The comparisons the paper's claim rests on: its heuristic against NLL and against the best fixed
# label scale, and the data row against the paper's heuristic.
# The two differences, the rest of the paper's order (heuristic > KL 0.01 > NLL > KL 0.5),
# and the data row against the heuristic it refits and against NLL.
PAIRS = (
    ("kl-heuristic", "nll"),
    ("kl-heuristic", "kl-0.01"),
    ("kl-0.01", "nll"),
    ("nll", "kl-0.50"),
    ("kl-data", "kl-heuristic"),
    ("kl-data", "nll"),
)

# Two-sided 95% quantiles of Student's t with 1-30 degrees of freedom.
T_975 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
    2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)  # fmt: skip


def finished_runs(ledger):
    """{row: {seed: scores}} of every run whose scores.json is in the ledger."""
    runs = {}
    for name in sorted(os.listdir(ledger)) if os.path.isdir(ledger) else []:
        path = os.path.join(ledger, name, "scores.json")
        if os.path.exists(path) and os.path.exists(os.path.join(ledger, name, "model.lnw")):
            scores = json.load(open(path))
            runs.setdefault(scores["row"], {})[scores["seed"]] = scores
    return runs


def mean_sd(values):
    """The mean and the sample standard deviation (None for one value) of the non-null values."""
    values = [v for v in values if v is not None]
    if not values:
        return None, None
    mean = sum(values) / len(values)
    if len(values) < 2:
        return mean, None
    return mean, math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1))


def paired_interval(differences):
    """The mean of paired differences and its two-sided 95% t interval (None below two pairs)."""
    mean, sd = mean_sd(differences)
    n = len([d for d in differences if d is not None])
    if sd is None:
        return mean, None, None
    half = T_975[min(n - 1, len(T_975)) - 1] * sd / math.sqrt(n)
    return mean, mean - half, mean + half


def figure(scores, truth, cls, key):
    """One figure of one run: mean AP (cls None) or a class's AP or calibration key, in percent for
    AP and coverage."""
    part = scores[truth]
    if cls is None:
        return 100 * part["mean_average_precision"]
    value = part["classes"][cls][key]
    if value is None:
        return None
    return 100 * value if key in ("average_precision", "all_coverage_50", "all_coverage_90") else value


def cell(values, digits):
    mean, sd = mean_sd(values)
    if mean is None:
        return "n/a"
    return f"{mean:.{digits}f}" + (f" +- {sd:.{digits}f}" if sd is not None else "")


def interval_cell(differences, digits):
    mean, low, high = paired_interval(differences)
    if mean is None:
        return "n/a"
    return f"{mean:+.{digits}f}" + (f" ({low:+.{digits}f}, {high:+.{digits}f})" if low is not None else "")


# The table's columns: (heading, truth, class or None, key, digits).
COLUMNS = [
    ("mean AP, true boxes", "against_true_boxes", None, None, 2),
    ("mean AP, labels", "against_labels", None, None, 2),
    *[(f"{c} AP, true", "against_true_boxes", c, "average_precision", 2) for c in CLASSES],
    *[(f"{c} gap, true", "against_true_boxes", c, "all_gap", 3) for c in CLASSES],
    *[(f"{c} 90% cov., true", "against_true_boxes", c, "all_coverage_90", 1) for c in CLASSES],
]


def markdown(runs, rows):
    lines = [
        "| row | seeds | " + " | ".join(c[0] for c in COLUMNS) + " |",
        "| --- | --- | " + " | ".join("---" for _ in COLUMNS) + " |",
    ]
    for row in rows:
        seeds = runs.get(row, {})
        if not seeds:
            continue
        cells = [cell([figure(s, t, c, k) for s in seeds.values()], d) for _, t, c, k, d in COLUMNS]
        lines.append(f"| {row} | {', '.join(map(str, sorted(seeds)))} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Paired differences over the training seeds both rows finished: mean and two-sided 95% t interval.",
        "",
        "| difference | seeds | " + " | ".join(c[0] for c in COLUMNS) + " |",
        "| --- | --- | " + " | ".join("---" for _ in COLUMNS) + " |",
    ]
    for a, b in PAIRS:
        common = sorted(set(runs.get(a, {})) & set(runs.get(b, {})))
        if not common:
            continue
        cells = []
        for _, t, c, k, d in COLUMNS:
            pairs = [(figure(runs[a][s], t, c, k), figure(runs[b][s], t, c, k)) for s in common]
            cells.append(interval_cell([x - y if None not in (x, y) else None for x, y in pairs], d))
        lines.append(f"| {a} - {b} | {', '.join(map(str, common))} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


COLOURS = {"vehicle": "#1f77b4", "bike": "#d62728", "pedestrian": "#2ca02c"}


def reliability_svg(row, seeds):
    """A reliability diagram of one row against true boxes: per class, the observed CDF averaged
    over the seeds at each expected level, and the diagonal of perfect calibration."""
    size, margin = 360, 50
    plot = size - 2 * margin

    def xy(expected, observed):
        return margin + expected * plot, size - margin - observed * plot

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{size}" height="{size + 20}" font-family="sans-serif" '
        'font-size="11">',
        f'<rect x="{margin}" y="{margin}" width="{plot}" height="{plot}" fill="none" stroke="#444"/>',
        f'<line x1="{margin}" y1="{size - margin}" x2="{size - margin}" y2="{margin}" stroke="#999" '
        'stroke-dasharray="4 3"/>',
        f'<text x="{size / 2}" y="{margin - 18}" text-anchor="middle" font-size="13">{row} '
        f"(seeds {', '.join(map(str, sorted(seeds)))}), true boxes</text>",
        f'<text x="{size / 2}" y="{size - 12}" text-anchor="middle">expected CDF</text>',
        f'<text x="14" y="{size / 2}" text-anchor="middle" transform="rotate(-90 14 {size / 2})">observed CDF</text>',
    ]
    for tick in (0, 0.25, 0.5, 0.75, 1):
        x, y = xy(tick, tick)
        parts.append(f'<text x="{x}" y="{size - margin + 14}" text-anchor="middle">{tick:g}</text>')
        parts.append(f'<text x="{margin - 6}" y="{y + 4}" text-anchor="end">{tick:g}</text>')
    legend = 0
    for cls in CLASSES:
        curves = [
            s["against_true_boxes"]["classes"][cls].get("calibration_curve")
            for s in seeds.values()
            if s["against_true_boxes"]["classes"][cls].get("calibration_curve")
        ]
        if not curves:
            continue
        expected = curves[0]["expected"]
        observed = [sum(c["observed"][i] for c in curves) / len(curves) for i in range(len(expected))]
        points = " ".join(f"{x:.1f},{y:.1f}" for x, y in (xy(e, o) for e, o in zip(expected, observed)))
        parts.append(f'<polyline points="{points}" fill="none" stroke="{COLOURS[cls]}" stroke-width="2"/>')
        gap = sum(abs(o - e) for e, o in zip(expected, observed)) / len(expected)
        parts.append(
            f'<text x="{margin + 8}" y="{margin + 16 + 14 * legend}" fill="{COLOURS[cls]}">{cls} '
            f"(gap {gap:.3f}, {len(curves)} run{'s' if len(curves) > 1 else ''})</text>"
        )
        legend += 1
    parts.append("</svg>")
    return "\n".join(parts) + "\n"
