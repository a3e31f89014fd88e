"""The thin training path on the simulator's boxes: lasernet-sim, lasernet-label-uncertainty, then
lasernet-train-regression with NLL, with KL and the heuristic label scales, and with KL and the
simulator's true annotation noise. Checks the paper's argument on these real runs.

usage: /usr/bin/python3 -m pytest tests/method/training_on_sim_test.py --bin BUILD/tools [--work DIR]
"""

import os
import subprocess
from types import SimpleNamespace

from lasernet_testing import tool


def final(args, sequence, *extra):
    out = subprocess.run(
        [args.train, "--sequence", sequence, *extra], check=True, capture_output=True, text=True
    ).stdout
    print(out.strip().splitlines()[0])
    print(out.strip().splitlines()[-1])
    fields = out.strip().splitlines()[-1].split()
    return {
        "scale": float(fields[1]),
        "grad_mean": float(fields[2]),
        "grad_log_scale": float(fields[3]),
        "scale_error": float(fields[6]),
    }


def test_training_on_sim(bin_dir, work):
    args = SimpleNamespace(
        sim=tool(bin_dir, "lasernet-sim"),
        uncertainty=tool(bin_dir, "lasernet-label-uncertainty"),
        train=tool(bin_dir, "lasernet-train-regression"),
        work=work,
    )
    sequence = os.path.join(args.work, "sequence")
    subprocess.run(
        [args.sim, "--out", sequence, "--sweeps", "6", "--seed", "4", "--azimuth-steps", "1000"],
        check=True,
        capture_output=True,
    )
    subprocess.run([args.uncertainty, "--sequence", sequence], check=True, capture_output=True)
    nll = final(args, sequence, "--loss", "nll")
    kl = final(args, sequence, "--loss", "kl")
    oracle = final(args, sequence, "--loss", "kl", "--oracle")
    failures = []
    # NLL: the scale collapses to SGD's floor sqrt(lr / 2) = 0.07 and the mean's gradient stays ~14.
    if not (nll["scale"] < 0.1 and nll["grad_mean"] > 10):
        failures.append(f"NLL did not collapse: {nll}")
    # KL told the true noise: gradients vanish and every b_hat is its label's b.
    if not (oracle["grad_mean"] < 0.01 and oracle["scale_error"] < 0.01):
        failures.append(f"KL with the true noise did not settle: {oracle}")
    # KL with the heuristic's scales keeps larger scales than NLL and far smaller gradients.
    if not (kl["scale"] > nll["scale"] and kl["grad_mean"] < nll["grad_mean"] / 5):
        failures.append(f"KL with heuristic scales: {kl} vs NLL {nll}")
    for f in failures:
        print("FAIL", f)
    assert not failures, f"{len(failures)} failure(s): {failures}"
