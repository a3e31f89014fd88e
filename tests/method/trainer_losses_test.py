"""The trainer's box-loss corner symmetry and class weights (tools/reference/train_lasernet.py),
on one hand-placed vehicle pixel.

A prediction of the label's rectangle listed from another corner (turned by 90 deg with length and
width swapped) is exact under --corner-symmetry quarter-turn: its KL with label scale b = 0.1 and
predicted scale 1 is, by hand, 8 (ln(1 / 0.1) + 0.1 - 1) = 11.2207 for the 8 coordinates, as for
the label's own listing. Under "none" the same prediction is metres off. A symmetry given per class
applies to that class's pixels only, and --corner-symmetry's parser names a wrong class or kind. A
focal weight w on the
pixel's class multiplies its focal loss by w. In float64, a tolerance of 1e-9 lies far above round-off
and far below the metres a wrong listing costs.
"""

import json
import math
import os

import torch

from lasernet_model import VALUES_PER_COMPONENT, head_channels
from lasernet_testing import MODELS
from train_lasernet import losses, parse_corner_symmetry


def one_pixel(config, heading, length, width):
    """A vehicle pixel at (10, 0) labelled with a 4 x 2 box at (12, 1) facing 0.3 rad; every vehicle
    component predicts the box at (12, 1) with the given heading and size, log-scale 0."""
    out = torch.zeros(1, head_channels(config), 1, 1, dtype=torch.float64)
    classes = len(config["head"]["classes"])
    out[0, 1, 0, 0] = 3.0  # vehicle logit
    for k in range(config["head"]["components"][0]):
        first = classes + 1 + VALUES_PER_COMPONENT * k
        values = [2.0, 1.0, math.cos(heading), math.sin(heading), length, width, 0.0, 0.0]
        out[0, first : first + VALUES_PER_COMPONENT, 0, 0] = torch.tensor(values, dtype=torch.float64)
    batch = {
        "occupied": torch.tensor([[[True]]]),
        "cls": torch.tensor([[[1]]]),
        "xy": torch.tensor([[[[10.0]], [[0.0]]]], dtype=torch.float64),
        "box": torch.tensor([[[[12.0, 1.0, 0.3, 4.0, 2.0]]]], dtype=torch.float64),
        "scale": torch.tensor([[[0.1]]], dtype=torch.float64),
    }
    return out, batch


def test_trainer_losses():
    config = json.load(open(os.path.join(MODELS, "lasernet-small-64x512.json")))
    expected = 8 * (math.log(1 / 0.1) + 0.1 - 1)
    failures = []

    def box_loss(heading, length, width, symmetry):
        out, batch = one_pixel(config, heading, length, width)
        return float(losses(out, batch, config, "kl-heuristic", 0.0, corner_symmetry=symmetry)[1])

    checks = [
        ("label's listing, none", box_loss(0.3, 4, 2, "none"), lambda v: abs(v - expected) < 1e-9),
        (
            "quarter-turned listing, quarter-turn",
            box_loss(0.3 - math.pi / 2, 2, 4, "quarter-turn"),
            lambda v: abs(v - expected) < 1e-9,
        ),
        (
            "half-turned listing, half-turn",
            box_loss(0.3 + math.pi, 4, 2, "half-turn"),
            lambda v: abs(v - expected) < 1e-9,
        ),
        # Off by metres at each corner: the divergence grows by about |error| / b_hat, several per coordinate.
        ("quarter-turned listing, none", box_loss(0.3 - math.pi / 2, 2, 4, "none"), lambda v: v > expected + 5),
        (
            "quarter-turned listing, half-turn",
            box_loss(0.3 - math.pi / 2, 2, 4, "half-turn"),
            lambda v: v > expected + 5,
        ),
        # Per class: the vehicle pixel follows the vehicle's entry, whatever the others say.
        (
            "quarter-turned listing, vehicle quarter-turn, others half-turn",
            box_loss(0.3 - math.pi / 2, 2, 4, ["quarter-turn", "half-turn", "half-turn"]),
            lambda v: abs(v - expected) < 1e-9,
        ),
        (
            "quarter-turned listing, vehicle half-turn, others quarter-turn",
            box_loss(0.3 - math.pi / 2, 2, 4, ["half-turn", "quarter-turn", "quarter-turn"]),
            lambda v: v > expected + 5,
        ),
    ]
    classes = config["head"]["classes"]
    parsed = parse_corner_symmetry("vehicle=quarter-turn,bike=half-turn,pedestrian=quarter-turn", classes)
    checks.append(
        ("parse per class", float(parsed == ["quarter-turn", "half-turn", "quarter-turn"]), lambda v: v == 1.0)
    )
    checks.append(
        ("parse one kind", float(parse_corner_symmetry("half-turn", classes) == ["half-turn"] * 3), lambda v: v == 1.0)
    )
    for text, named in (
        ("vehicle=half-turn,truck=none,bike=none,pedestrian=none", "'truck'"),
        ("vehicle=half-turn,bike=sideways,pedestrian=none", "'sideways'"),
        ("vehicle=half-turn,bike=none", "pedestrian"),
        ("vehicle=none,vehicle=half-turn,bike=none,pedestrian=none", "twice"),
        ("diagonal", "'diagonal'"),
    ):
        try:
            parse_corner_symmetry(text, classes)
            message = ""
        except ValueError as error:
            message = str(error)
        checks.append(
            (f"parse error for '{text}' names {named}: {message}", float(named in message), lambda v: v == 1.0)
        )
    out, batch = one_pixel(config, 0.3, 4, 2)
    plain = float(losses(out, batch, config, "kl-heuristic", 0.0)[0])
    weighted = float(losses(out, batch, config, "kl-heuristic", 0.0, class_weights=[1, 5, 1, 1])[0])
    checks.append(
        ("focal weight 5 on vehicles", weighted, lambda v: plain > 0 and abs(v - 5 * plain) < 1e-12 * (1 + v))
    )
    print(f"the box loss of an exact prediction: {expected:.6f}")
    for name, value, ok in checks:
        print(f"{'ok  ' if ok(value) else 'FAIL'}  {name}: {value:.6f}")
        failures += [] if ok(value) else [name]
    assert not failures, f"{len(failures)} failure(s): {failures}"
