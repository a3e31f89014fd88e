#!/usr/bin/python3
"""The paper's ablation as a campaign that outlives a session: every row of the grid trained from
scratch with the shipped recipe, several training seeds each, each finished run scored through the
C++ pipeline, all of it kept in a ledger that is committed to the repository.

  ablation_campaign.py run --bin BUILD/tools [--ledger DIR] [--work DIR] [--minutes M]
                           [--parallel N --threads T] [--rows R,...] [--seeds 1-3] [--steps 7200]
                           [--stop-at-step K]
  ablation_campaign.py status [--ledger DIR]
  ablation_campaign.py rescore --bin BUILD/tools [--ledger DIR] [--work DIR]
  ablation_campaign.py report [--ledger DIR] [--markdown FILE] [--figures DIR] [--seeds 1-3]

run: takes the grid's runs in order (every row's seed 1, then every row's seed 2, ...), skips those
the ledger has finished, resumes one the ledger holds a checkpoint of, and trains --parallel runs
at a time, each of --threads threads, until the grid is done or --minutes have passed; a run the
budget stops leaves LEDGER/RUN/checkpoint.pt and train.log (commit them: the next run goes on from
there); --stop-at-step K stops each run it trains at step K the same way, whatever the clock.
A finished run leaves LEDGER/RUN/model.lnw, train.log and scores.json, and its checkpoint
goes. The training data (1200 sweeps, simulator seeds 2001-2040) and the scoring set (600 sweeps,
seeds 1601-1630, against true boxes and against labels, raw scales: no post-hoc calibration) are
simulated into --work when missing; both are deterministic, so every session scores alike. No
choice of the campaign is made on the scoring set. The data row (kl-data) trains on label scales
from the heuristic with its constants fitted to the training labels' errors (fit_label_anchors.py,
run on the training data when missing; the fit is kept as LEDGER/data-row-anchors.json).

rescore: adds what a newer lasernet-eval reports to finished runs' scores. report: the table (mean
+- sd per row, paired differences with 95% intervals) and a reliability diagram per row
(ablation_report.py).
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import time

import ablation_report
from seed_ranges import seeds_of

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
PY = "/usr/bin/python3"
CONFIG = os.path.join(ROOT, "models", "lasernet-small-64x512.json")
# The shipped 7200-step recipe (docs/log/results.md, "The model shipped before (7200 steps)"), less the
# box loss, which is what the rows vary.
RECIPE = [
    "--corner-symmetry",
    "quarter-turn",
    "--class-weights",
    "1,1,4,4",
    "--schedule",
    "cosine",
    "--autocast",
    "bf16",
    "--channels-last",
    "--lr",
    "2e-3",
]
# Phase 1 of the ablation (the paper's Table I rows that decide its claim).
ROWS = {
    "nll": ["--box-loss", "nll"],
    "kl-0.50": ["--box-loss", "kl", "--label-scale", "0.5"],
    "kl-0.01": ["--box-loss", "kl", "--label-scale", "0.01"],
    "kl-heuristic": ["--box-loss", "kl-heuristic"],
    # The heuristic with its constants fitted to the training labels' known errors
    # (fit_label_anchors.py), instead of the paper's hand-set anchors.
    "kl-data": ["--box-loss", "kl-heuristic", "--uncertainty-file", "label_uncertainty_data.json"],
}
DATA_ANCHORS = "data-row-anchors.json"
TRAIN_SEEDS, TRAIN_SWEEPS = "2001-2040", 30
SCORE_SEEDS, SCORE_SWEEPS = "1601-1630", 20
# The paper's IoU thresholds: 0.7 for vehicles, 0.5 for bikes and pedestrians.
IOUS = {"vehicle": 0.7, "bike": 0.5, "pedestrian": 0.5}


def run_names(rows, seeds):
    return [f"{row}-seed{seed}" for seed in seeds for row in rows]


def split_name(name):
    row, seed = name.rsplit("-seed", 1)
    return row, int(seed)


def finished(ledger, name):
    return all(os.path.exists(os.path.join(ledger, name, f)) for f in ("model.lnw", "scores.json", "train.log"))


def prepare_data(args):
    train = os.path.join(args.work, "train")
    if not os.path.exists(os.path.join(train, "prepared")):
        subprocess.run(
            [
                PY,
                os.path.join(HERE, "train_lasernet.py"),
                "prepare",
                "--bin",
                args.bin,
                "--data",
                train,
                "--config",
                CONFIG,
                "--seeds",
                args.train_seeds,
                "--sweeps",
                str(args.train_sweeps),
            ],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        open(os.path.join(train, "prepared"), "w").write(f"{args.train_seeds} x {args.train_sweeps}\n")
    if "kl-data" in args.rows and not os.path.exists(os.path.join(train, DATA_ANCHORS)):
        subprocess.run(
            [
                PY,
                os.path.join(HERE, "fit_label_anchors.py"),
                "--data",
                train,
                "--json",
                os.path.join(train, DATA_ANCHORS + ".partial"),
                "--apply",
                "label_uncertainty_data.json",
                "--bin",
                args.bin,
            ],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        os.replace(os.path.join(train, DATA_ANCHORS + ".partial"), os.path.join(train, DATA_ANCHORS))
    if "kl-data" in args.rows:
        # The data row's fit, kept beside its runs.
        shutil.copy(os.path.join(train, DATA_ANCHORS), os.path.join(args.ledger, DATA_ANCHORS))
    return train


def eval_figures(report):
    """AP and raw-scale calibration per class from lasernet-eval's --json report."""
    out = {}
    for cls, c in report["classes"].items():
        # A class with no matched corner has no calibration: its figures are null.
        cal = c.get("calibration")
        out[cls] = {
            "average_precision": c["average_precision"],
            **{
                f"{axis}_{k}": cal[axis][k]["value"] if cal and axis in cal else None
                for axis in ("all", "along", "across")
                for k in ("gap", "coverage_50", "coverage_90", "median_scale", "mean_nll")
            },
            # The reliability diagram of all corner coordinates (ablation_report.py draws it).
            "calibration_curve": c.get("calibration_curve"),
        }
    return out


def score(args, name, model):
    """scores.json's figures: AP per class at the paper's IoUs and the mean, and calibration, against
    true boxes and against the labels, on the scoring set."""
    work = os.path.join(args.work, "scores", name)
    shutil.rmtree(work, ignore_errors=True)
    subprocess.run(
        [
            PY,
            os.path.join(HERE, "evaluate_model.py"),
            "--model",
            model,
            "--bin",
            args.bin,
            "--work",
            work,
            "--data",
            os.path.join(args.work, "score-set"),
            "--seeds",
            args.score_seeds,
            "--sweeps",
            str(args.score_sweeps),
            "--detect-only",
            "--uncalibrated",
            "--threads",
            str(args.threads),
        ],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return evaluate(args, work)


def evaluate(args, work):
    """lasernet-eval's figures of the detections score() left in WORK, against true boxes and labels."""
    merged = os.path.join(work, "merged")
    figures = {}
    for truth in ("true", "label"):
        report_path = os.path.join(work, f"eval-{truth}.json")
        subprocess.run(
            [
                os.path.join(args.bin, "eval", "lasernet-eval"),
                "--labels",
                merged,
                "--detections",
                os.path.join(merged, "detections"),
                "--truth",
                truth,
                "--json",
                report_path,
                *[a for cls, iou in IOUS.items() for a in ("--iou", f"{cls}={iou}")],
            ],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        report = json.load(open(report_path))
        figures[f"against_{'true_boxes' if truth == 'true' else 'labels'}"] = {
            "mean_average_precision": report["mean_average_precision"],
            "classes": eval_figures(report),
        }
    return figures


def launch(args, name):
    """Starts the training of one run (resumed from the ledger's checkpoint where there is one)."""
    row, seed = split_name(name)
    out = os.path.join(args.work, "runs", name)
    kept = os.path.join(args.ledger, name)
    resume = os.path.exists(os.path.join(kept, "checkpoint.pt"))
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    if resume:
        shutil.copy(os.path.join(kept, "checkpoint.pt"), out)
        if os.path.exists(os.path.join(kept, "log.txt")):
            shutil.copy(os.path.join(kept, "log.txt"), out)
    minutes = max(0.5, (args.deadline - time.time()) / 60)
    command = (
        [
            PY,
            os.path.join(HERE, "train_lasernet.py"),
            "train",
            "--data",
            args.train_data,
            "--config",
            CONFIG,
            "--out",
            out,
            "--steps",
            str(args.steps),
            "--minutes",
            f"{minutes:.2f}",
            "--threads",
            str(args.threads),
            "--seed",
            str(seed),
            *RECIPE,
            *ROWS[row],
        ]
        + (["--resume"] if resume else [])
        + (["--stop-at-step", str(args.stop_at_step)] if args.stop_at_step is not None else [])
    )
    os.makedirs(kept, exist_ok=True)
    log = open(os.path.join(kept, "train.log.partial"), "a")
    log.write(f"$ {' '.join(command)}\n")
    log.flush()
    return subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT), log, time.time()


def checkpoint_step(path):
    import torch

    return int(torch.load(path, map_location="cpu", weights_only=False)["step"])


def compact_log(path):
    """The trainer redraws its progress line with carriage returns: keep each line's last state."""
    text = open(path, errors="replace").read()
    open(path, "w").write("\n".join(line.rsplit("\r", 1)[-1] for line in text.split("\n")))


def collect(args, name, started):
    """After a run's process ended: the ledger gets its finished model and scores, or its checkpoint."""
    out = os.path.join(args.work, "runs", name)
    kept = os.path.join(args.ledger, name)
    compact_log(os.path.join(kept, "train.log.partial"))
    checkpoint = os.path.join(out, "checkpoint.pt")
    step = checkpoint_step(checkpoint) if os.path.exists(checkpoint) else 0
    for f in ("log.txt",):
        if os.path.exists(os.path.join(out, f)):
            shutil.copy(os.path.join(out, f), os.path.join(kept, f))
    seconds = time.time() - started
    timing_path = os.path.join(kept, "seconds.json")
    timing = json.load(open(timing_path)) if os.path.exists(timing_path) else {"seconds": 0.0, "sittings": 0}
    timing = {"seconds": timing["seconds"] + seconds, "sittings": timing["sittings"] + 1}
    json.dump(timing, open(timing_path, "w"))
    if step < args.steps or not os.path.exists(os.path.join(out, "model.pt")):
        if os.path.exists(checkpoint):
            shutil.copy(checkpoint, os.path.join(kept, "checkpoint.pt"))
            print(f"{name}: stopped at step {step} of {args.steps}; LEDGER/{name}/checkpoint.pt resumes it", flush=True)
        else:
            print(f"{name}: stopped before its first step (the budget ran out while it loaded)", flush=True)
        return
    model = os.path.join(kept, "model.lnw")
    subprocess.run(
        [
            os.path.join(args.bin, "convert", "lasernet-convert"),
            "--checkpoint",
            os.path.join(out, "model.pt"),
            "--output",
            model,
        ],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    row, seed = split_name(name)
    scores = {
        "row": row,
        "seed": seed,
        "steps": step,
        "samples": step * 2,
        "seconds": round(timing["seconds"], 1),
        "sittings": timing["sittings"],
        "threads": args.threads,
        "parallel_runs": args.parallel,
        "train_data": f"simulator seeds {args.train_seeds}, {args.train_sweeps} sweeps each",
        "score_set": f"simulator seeds {args.score_seeds}, {args.score_sweeps} sweeps each",
        "ious": IOUS,
        "options": RECIPE + ROWS[row],
        **score(args, name, model),
    }
    write_scores(os.path.join(kept, "scores.json"), scores)
    os.replace(os.path.join(kept, "train.log.partial"), os.path.join(kept, "train.log"))
    for f in ("checkpoint.pt", "seconds.json"):
        if os.path.exists(os.path.join(kept, f)):
            os.remove(os.path.join(kept, f))
    m = scores["against_true_boxes"]
    print(
        f"{name}: finished, {step} steps in {timing['seconds'] / 60:.1f} min; mean AP (true boxes) "
        f"{100 * m['mean_average_precision']:.2f}",
        flush=True,
    )


def command_run(args):
    for row in args.rows:
        if row not in ROWS:
            sys.exit(f"ablation_campaign.py: --rows: no row '{row}' (rows: {', '.join(ROWS)})")
    args.deadline = time.time() + 60 * args.minutes
    # No run starts in the budget's last minute (or last half, for a budget under two minutes): it
    # would spend it loading.
    margin = min(60.0, 30.0 * args.minutes)
    os.makedirs(args.ledger, exist_ok=True)
    args.train_data = prepare_data(args)
    todo = [n for n in run_names(args.rows, args.seeds) if not finished(args.ledger, n)]
    # Runs with a checkpoint first: they are the nearest to done.
    todo.sort(key=lambda n: not os.path.exists(os.path.join(args.ledger, n, "checkpoint.pt")))
    running = []
    while running or (todo and time.time() < args.deadline - margin):
        while todo and len(running) < args.parallel and time.time() < args.deadline - margin:
            name = todo.pop(0)
            process, log, started = launch(args, name)
            running.append((name, process, log, started))
            print(f"{name}: training", flush=True)
        for entry in list(running):
            name, process, log, started = entry
            if process.poll() is None:
                continue
            log.close()
            running.remove(entry)
            if process.returncode != 0:
                sys.exit(
                    f"ablation_campaign.py: {name}: the trainer failed (exit {process.returncode}); see "
                    f"{os.path.join(args.ledger, name, 'train.log.partial')}"
                )
            collect(args, name, started)
        time.sleep(1)
    done = sum(finished(args.ledger, n) for n in run_names(args.rows, args.seeds))
    print(f"ablation: {done} of {len(args.rows) * len(args.seeds)} runs finished")


def command_status(args):
    for name in sorted(os.listdir(args.ledger)) if os.path.isdir(args.ledger) else []:
        path = os.path.join(args.ledger, name)
        if finished(args.ledger, name):
            s = json.load(open(os.path.join(path, "scores.json")))
            print(
                f"{name}: finished, {s['steps']} steps, {s['seconds'] / 60:.1f} min, mean AP "
                f"{100 * s['against_true_boxes']['mean_average_precision']:.2f} (true boxes), "
                f"{100 * s['against_labels']['mean_average_precision']:.2f} (labels)"
            )
        elif os.path.exists(os.path.join(path, "checkpoint.pt")):
            print(f"{name}: in progress, step {checkpoint_step(os.path.join(path, 'checkpoint.pt'))}")


def write_scores(path, scores):
    json.dump(scores, open(path + ".partial", "w"), indent=1)
    os.replace(path + ".partial", path)


def command_rescore(args):
    """Adds what a newer lasernet-eval reports (the reliability curve) to finished runs' scores: from
    the detections their scoring left in --work where they are still there (their APs must come out
    as recorded, or the evaluator changed and nothing is written), or by detecting again."""
    for name in sorted(os.listdir(args.ledger)):
        if not finished(args.ledger, name):
            continue
        path = os.path.join(args.ledger, name, "scores.json")
        scores = json.load(open(path))
        truth = scores["against_true_boxes"]["classes"]
        if all(c.get("calibration_curve") is not None or c.get("all_gap") is None for c in truth.values()):
            continue
        work = os.path.join(args.work, "scores", name)
        if os.path.isdir(os.path.join(work, "merged", "detections")):
            figures = evaluate(args, work)
            for part in figures:
                if figures[part]["mean_average_precision"] != scores[part]["mean_average_precision"]:
                    sys.exit(
                        f"{name}: {part} mean AP {figures[part]['mean_average_precision']} from its kept detections, "
                        f"{scores[part]['mean_average_precision']} recorded: the evaluator changed; nothing written"
                    )
            how = "its kept detections"
        else:
            figures = score(args, name, os.path.join(args.ledger, name, "model.lnw"))
            how = "detecting again"
        scores.update(figures)
        write_scores(path, scores)
        print(f"{name}: rescored from {how}", flush=True)


def command_report(args):
    runs = ablation_report.finished_runs(args.ledger)
    if args.seeds:
        wanted = set(seeds_of(args.seeds))
        runs = {row: {k: v for k, v in seeds.items() if k in wanted} for row, seeds in runs.items()}
        runs = {row: seeds for row, seeds in runs.items() if seeds}
    rows = list(ROWS) + sorted(set(runs) - set(ROWS))
    text = ablation_report.markdown(runs, rows)
    if args.markdown:
        open(args.markdown, "w").write(text)
    else:
        print(text, end="")
    if args.figures:
        os.makedirs(args.figures, exist_ok=True)
        for row in rows:
            if row in runs:
                with open(os.path.join(args.figures, f"calibration-{row}.svg"), "w") as f:
                    f.write(ablation_report.reliability_svg(row, runs[row]))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    for name in ("run", "status", "rescore", "report"):
        p = sub.add_parser(name)
        p.add_argument("--ledger", default=os.path.join(ROOT, "docs", "results", "ablation"))
        if name == "status":
            p.set_defaults(run=command_status)
            continue
        if name == "report":
            p.add_argument("--markdown", help="write the table here (default: standard output)")
            p.add_argument("--figures", help="write calibration-ROW.svg per row into this folder")
            p.add_argument("--seeds", help="only these training seeds (1-3, 1,4): phase 1 apart from what came after")
            p.set_defaults(run=command_report)
            continue
        p.add_argument("--bin", required=True)
        p.add_argument("--work", default=os.path.join(ROOT, "build", "ablation-campaign"))
        if name == "rescore":
            p.add_argument("--threads", type=int, default=2)
            p.add_argument("--score-seeds", default=SCORE_SEEDS)
            p.add_argument("--score-sweeps", type=int, default=SCORE_SWEEPS)
            p.set_defaults(run=command_rescore)
            continue
        p.add_argument("--minutes", type=float, default=60)
        p.add_argument("--parallel", type=int, default=1)
        p.add_argument("--threads", type=int, default=2)
        p.add_argument("--rows", default=",".join(ROWS))
        p.add_argument("--seeds", default="1-3")
        p.add_argument("--steps", type=int, default=7200)
        p.add_argument("--stop-at-step", type=int)
        p.add_argument("--train-seeds", default=TRAIN_SEEDS)
        p.add_argument("--train-sweeps", type=int, default=TRAIN_SWEEPS)
        p.add_argument("--score-seeds", default=SCORE_SEEDS)
        p.add_argument("--score-sweeps", type=int, default=SCORE_SWEEPS)
        p.set_defaults(run=command_run)
    args = parser.parse_args()
    if args.command == "run":
        args.rows = args.rows.split(",")
        args.seeds = seeds_of(args.seeds)
    args.run(args)


if __name__ == "__main__":
    main()
