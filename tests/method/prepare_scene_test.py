"""train_lasernet.py prepare --bikes N: the simulator gets the count, the record says it, and a
folder prepared for another scene is refused rather than silently reused.

One seed, 2 sweeps, prepared twice: with the simulator's defaults (4 bikes a scene) and with
--bikes 12. Each bike is a track of its own, so the labels of a sweep hold as many distinct bike
tracks as the scene placed: the defaults' at most 4, the other's more than 4 and at most 12 (the
simulator gives up on an actor it cannot place free of the others after 50 tries, so the exact
count is not fixed). Preparing the second folder again with the defaults must fail and name it.

usage: /usr/bin/python3 -m pytest tests/method/prepare_scene_test.py --bin BUILD/tools [--work DIR]
"""

import glob
import json
import os
import shutil
import subprocess
import sys
from types import SimpleNamespace

from lasernet_testing import ROOT, Checks


TRAIN = os.path.join(ROOT, "tools", "reference", "train_lasernet.py")
CONFIG = os.path.join(ROOT, "models", "lasernet-small-64x512.json")


def prepare(args, data, extra):
    return subprocess.run(
        [
            sys.executable,
            TRAIN,
            "prepare",
            "--bin",
            args.bin,
            "--data",
            data,
            "--config",
            CONFIG,
            "--seeds",
            "7",
            "--sweeps",
            "2",
        ]
        + extra,
        capture_output=True,
        text=True,
    )


def bike_tracks(data):
    tracks = set()
    for path in glob.glob(os.path.join(data, "seq007", "labels", "*.json")):
        tracks |= {o["track"] for o in json.load(open(path))["objects"] if o["class"] == "bike"}
    return len(tracks)


def test_prepare_scene(bin_dir, work):
    args = SimpleNamespace(bin=bin_dir, work=work)
    shutil.rmtree(args.work, ignore_errors=True)
    defaults, more = os.path.join(args.work, "defaults"), os.path.join(args.work, "bikes12")
    check = Checks()

    for data, extra in ((defaults, []), (more, ["--bikes", "12"])):
        result = prepare(args, data, extra)
        check(
            f"prepare {' '.join(extra) or '(defaults)'} succeeds: {result.stderr.strip()[-300:]}",
            result.returncode == 0,
        )
    few, many = bike_tracks(defaults), bike_tracks(more)
    check(f"defaults: {few} bike tracks (1-4)", 1 <= few <= 4)
    check(f"--bikes 12: {many} bike tracks (5-12)", 4 < many <= 12)
    record = json.load(open(os.path.join(more, "seq007", "scene.json")))
    check(f"the record says 12 bikes: {record}", record == {"vehicles": None, "bikes": 12, "pedestrians": None})
    again = prepare(args, more, [])
    check(
        f"the 12-bike folder refused for the defaults, naming it: {again.stderr.strip()}",
        again.returncode != 0 and os.path.join(more, "seq007") in again.stderr,
    )
    same = prepare(args, more, ["--bikes", "12"])
    check("the 12-bike folder kept for --bikes 12", same.returncode == 0)
    check.verify()
