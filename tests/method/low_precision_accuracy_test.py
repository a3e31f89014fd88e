"""The shipped model in bf16 and in int8 against its fp32 detections on the fixed held-out sweeps
(seeds 101-103, 60 sweeps), through tools/reference/compare_precisions.py, whose docstring derives
the bounds: bf16 within 2.0 AP points with 98% of fp32's detections matched; int8 within 4.0
points with 93% matched. Skipped (exit 77 for ctest) where the CPU cannot run the precision.

usage: /usr/bin/python3 -m pytest tests/method/low_precision_accuracy_test.py[::test_bf16_accuracy]
       --bin BUILD/tools --work DIR
"""

import os

import pytest

from compare_precisions import compare, parse_options


def held_within(bin_dir, work, precision, *bounds):
    failures = compare(parse_options(["--bin", bin_dir, "--work", work, "--precision", precision, *bounds]))
    if failures is None:
        pytest.skip(f"this CPU cannot run {precision}")
    assert not failures, f"{precision} moved the detections beyond the bounds: {failures}"


def test_bf16_accuracy(bin_dir, work):
    held_within(bin_dir, os.path.join(work, "bf16"), "bf16", "--max-ap-points", "2.0", "--min-matched", "0.98")


def test_int8_accuracy(bin_dir, work):
    held_within(bin_dir, os.path.join(work, "int8"), "int8", "--max-ap-points", "4.0", "--min-matched", "0.93")
