"""The ablation campaign's bookkeeping end to end on a tiny grid (one row, one seed, 40 steps on 4
simulated sweeps, scored on 2): a sitting stopped mid-run (--stop-at-step, so that the stop does
not depend on the machine's speed) leaves a checkpoint in the ledger and no model; the next call
resumes from it and finishes with model.lnw, train.log and scores.json (whose figures are
lasernet-eval's), removing the checkpoint; a third call has nothing to do. And the trainer's --seed
gives different initial weights.

usage: /usr/bin/python3 -m pytest tests/method/ablation_campaign_test.py --bin BUILD/tools --work DIR
"""

import json
import os
import shutil
import subprocess
import sys
from types import SimpleNamespace

import torch

from lasernet_testing import ROOT, Checks


CAMPAIGN = os.path.join(ROOT, "tools", "reference", "ablation_campaign.py")
TRAINER = os.path.join(ROOT, "tools", "reference", "train_lasernet.py")


def test_ablation_campaign(bin_dir, work):
    args = SimpleNamespace(bin=bin_dir, work=work)
    shutil.rmtree(args.work, ignore_errors=True)
    ledger, work = os.path.join(args.work, "ledger"), os.path.join(args.work, "campaign")
    check = Checks()

    def campaign(*options):
        return subprocess.run(
            [
                sys.executable,
                CAMPAIGN,
                "run",
                "--bin",
                args.bin,
                "--ledger",
                ledger,
                "--work",
                work,
                "--rows",
                "nll",
                "--seeds",
                "1",
                "--steps",
                "40",
                "--minutes",
                "10",
                "--train-seeds",
                "2001",
                "--train-sweeps",
                "4",
                "--score-seeds",
                "1601",
                "--score-sweeps",
                "2",
                *options,
            ],
            capture_output=True,
            text=True,
            timeout=900,
        )

    run = os.path.join(ledger, "nll-seed1")
    # Step 6 closes the third epoch (4 sweeps, 2 per step), where the trainer writes its checkpoint.
    first = campaign("--stop-at-step", "6")
    check("a sitting stopped at a step ends the call cleanly", first.returncode == 0, first.stdout + first.stderr)
    check(
        "and leaves the run's checkpoint, no model",
        os.path.exists(os.path.join(run, "checkpoint.pt")) and not os.path.exists(os.path.join(run, "model.lnw")),
        str(os.listdir(run) if os.path.isdir(run) else None),
    )
    step = (
        torch.load(os.path.join(run, "checkpoint.pt"), weights_only=False)["step"]
        if os.path.exists(os.path.join(run, "checkpoint.pt"))
        else -1
    )
    check("stopped at that step", step == 6, str(step))
    check("and says so", "nll-seed1: stopped at step 6 of 40" in first.stdout, first.stdout)
    second = campaign()
    check(
        "the next call finishes the run",
        second.returncode == 0 and "nll-seed1: finished, 40 steps" in second.stdout,
        second.stdout + second.stderr,
    )
    log = open(os.path.join(run, "train.log")).read() if os.path.exists(os.path.join(run, "train.log")) else ""
    check("resuming from the checkpoint", "resumed at epoch" in log and f"step {step}" in log, log[-600:])
    check(
        "the ledger holds model.lnw, train.log, scores.json and no checkpoint",
        sorted(os.listdir(run)) == ["log.txt", "model.lnw", "scores.json", "train.log"],
        str(sorted(os.listdir(run))),
    )
    assert os.path.exists(
        os.path.join(run, "scores.json")
    ), f"no scores.json, the rest cannot be checked: {check.failures}"
    scores = json.load(open(os.path.join(run, "scores.json")))
    check(
        "scores.json names the run",
        scores["row"] == "nll"
        and scores["seed"] == 1
        and scores["steps"] == 40
        and scores["samples"] == 80
        and scores["seconds"] > 0
        and scores["sittings"] == 2,
        json.dumps(scores)[:300],
    )
    report = json.load(open(os.path.join(work, "scores", "nll-seed1", "eval-true.json")))
    check(
        "its figures are lasernet-eval's",
        scores["against_true_boxes"]["mean_average_precision"] == report["mean_average_precision"]
        and scores["against_true_boxes"]["classes"]["vehicle"]["average_precision"]
        == report["classes"]["vehicle"]["average_precision"],
    )
    coverage = scores["against_labels"]["classes"]["vehicle"]["all_coverage_90"]
    check(
        "against labels too, calibration null where nothing matched",
        "against_labels" in scores and (coverage is None or 0 <= coverage <= 1),
        json.dumps(scores["against_labels"])[:300],
    )
    curve = scores["against_true_boxes"]["classes"]["vehicle"]["calibration_curve"]
    check(
        "with the reliability curve lasernet-eval reports (null where nothing matched)",
        curve is None or (len(curve["expected"]) == 99 and len(curve["observed"]) == 99),
        json.dumps(curve)[:200],
    )
    # rescore has nothing to add to a run scored by this lasernet-eval; report tables the run.
    rescored = subprocess.run(
        [sys.executable, CAMPAIGN, "rescore", "--bin", args.bin, "--ledger", ledger, "--work", work],
        capture_output=True,
        text=True,
        timeout=300,
    )
    check("rescore leaves a current run as it is", rescored.returncode == 0 and rescored.stdout == "", rescored.stdout)
    figures = os.path.join(args.work, "figures")
    reported = subprocess.run(
        [sys.executable, CAMPAIGN, "report", "--ledger", ledger, "--figures", figures],
        capture_output=True,
        text=True,
        timeout=300,
    )
    check(
        "report tables the run and draws its row",
        reported.returncode == 0
        and "| nll | 1 | " in reported.stdout
        and open(os.path.join(figures, "calibration-nll.svg")).read().startswith("<svg"),
        reported.stdout + reported.stderr,
    )
    third = campaign()
    check(
        "a third call has nothing to do",
        third.returncode == 0 and "1 of 1 runs finished" in third.stdout and "training" not in third.stdout,
        third.stdout,
    )

    # --seed: two seeds, different starting weights (a step at rate 0 keeps them as they began).
    models = []
    for seed in (1, 2):
        out = os.path.join(args.work, f"seed{seed}")
        subprocess.run(
            [
                sys.executable,
                TRAINER,
                "train",
                "--data",
                os.path.join(work, "train"),
                "--config",
                os.path.join(ROOT, "models", "lasernet-small-64x512.json"),
                "--out",
                out,
                "--steps",
                "1",
                "--lr",
                "0",
                "--seed",
                str(seed),
            ],
            check=True,
            capture_output=True,
            timeout=600,
        )
        models.append(torch.load(os.path.join(out, "model.pt"), weights_only=False)["state_dict"])
    name = next(k for k in models[0] if k.endswith("weight"))
    check("--seed changes the initial weights", not torch.equal(models[0][name], models[1][name]))
    check.verify()
