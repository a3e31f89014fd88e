"""The C++ losses and their analytic gradients against PyTorch autograd of the trainer's torch
losses (tools/reference/lasernet_losses.py: paper eqs. 4 and 11; focal loss), on a grid of
errors, label scales and predicted scales.

usage: /usr/bin/python3 -m pytest tests/parity/loss_parity_test.py --dump BUILD/tests/loss_dump [--work DIR]

Values travel as float32 (.npy), so the comparison allows 2e-6 relative plus 1e-6 absolute:
a few float32 ulps of each value; a wrong term or sign is off by far more.
"""

import os
import subprocess

import numpy as np
import torch

from lasernet_losses import focal_loss as focal, laplace_kl as kl, laplace_nll as nll


def close(name, ours, expected):
    error = np.abs(ours - expected)
    bound = 2e-6 * np.abs(expected) + 1e-6
    ok = bool(np.all(error <= bound))
    print(
        f"{'ok  ' if ok else 'FAIL'}  {name}: max |diff| {error.max():.2e}, "
        f"worst ratio to bound {(error / bound).max():.2f}"
    )
    return ok


def test_loss_parity(dump, work):
    os.makedirs(work, exist_ok=True)
    grid = np.array(
        [
            (0.3, 0.3 - e, b, bh)
            for e in (-3, -0.7, -0.05, 0.02, 0.4, 2.5)
            for b in (0.01, 0.1, 0.5, 2.0)
            for bh in (0.02, 0.2, 1.0, 3.0)
        ],
        dtype=np.float32,
    )
    np.save(os.path.join(work, "laplace-in.npy"), grid)
    subprocess.run(
        [dump, "laplace", os.path.join(work, "laplace-in.npy"), os.path.join(work, "laplace-out.npy")], check=True
    )
    ours = np.load(os.path.join(work, "laplace-out.npy")).astype(np.float64)
    t = torch.tensor(grid, dtype=torch.float64)
    y, y_hat, b, b_hat = t[:, 0], t[:, 1].clone().requires_grad_(), t[:, 2], t[:, 3].clone().requires_grad_()
    results = []
    for offset, value in ((0, nll(y, y_hat, b_hat)), (3, kl(y, y_hat, b, b_hat))):
        d_mean, d_scale = torch.autograd.grad(value.sum(), (y_hat, b_hat))
        label = "NLL" if offset == 0 else "KL"
        results.append(close(f"{label} value", ours[:, offset], value.detach().numpy()))
        results.append(close(f"{label} d/dy_hat", ours[:, offset + 1], d_mean.numpy()))
        results.append(close(f"{label} d/db_hat", ours[:, offset + 2], d_scale.numpy()))

    rng = np.random.default_rng(3)
    logits = (rng.standard_normal((200, 4)) * 3).astype(np.float32)
    target = rng.integers(0, 4, 200)
    rows = np.concatenate([logits, target[:, None].astype(np.float32)], 1)
    np.save(os.path.join(work, "focal-in.npy"), rows)
    for gamma in (0.0, 2.0):
        out_path = os.path.join(work, f"focal-out-{gamma}.npy")
        subprocess.run([dump, "focal", os.path.join(work, "focal-in.npy"), out_path, str(gamma)], check=True)
        ours = np.load(out_path).astype(np.float64)
        z = torch.tensor(logits, dtype=torch.float64, requires_grad=True)
        value = focal(z, torch.tensor(target), gamma)
        (grad,) = torch.autograd.grad(value.sum(), (z,))
        results.append(close(f"focal gamma={gamma} value", ours[:, 0], value.detach().numpy()))
        results.append(close(f"focal gamma={gamma} d/dlogits", ours[:, 1:], grad.numpy()))
    assert all(results), f"{results.count(False)} of {len(results)} comparisons beyond their bound"
