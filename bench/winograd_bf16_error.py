#!/usr/bin/python3
"""The measurement behind leaving out a bf16 Winograd (docs/performance.md, "Winograd"): the error
of one 3x3 convolution (random ReLU inputs, weights of a 1/sqrt(fan_in) scale, 32 x 64 pixels) in
float64 against the exact result, relative to its RMS, when its inputs and weights are rounded to
bf16 as the direct bf16 kernel takes them, and when Winograd F(4x4, 3x3) rounds its transformed
inputs V and weights U to bf16 instead (bf16 products, exact sums: what a vdpbf16ps GEMM over the
36 points would compute). Prints one line per channel count.

usage: /usr/bin/python3 bench/winograd_bf16_error.py
"""

import math

import torch

torch.manual_seed(0)
Bt = torch.tensor(
    [
        [4, 0, -5, 0, 1, 0],
        [0, -4, -4, 1, 1, 0],
        [0, 4, -4, -1, 1, 0],
        [0, -2, -1, 2, 1, 0],
        [0, 2, -1, -2, 1, 0],
        [0, 4, 0, -5, 0, 1],
    ],
    dtype=torch.float64,
)
G = torch.tensor(
    [
        [1 / 4, 0, 0],
        [-1 / 6, -1 / 6, -1 / 6],
        [-1 / 6, 1 / 6, -1 / 6],
        [1 / 24, 1 / 12, 1 / 6],
        [1 / 24, -1 / 12, 1 / 6],
        [0, 0, 1],
    ],
    dtype=torch.float64,
)
At = torch.tensor(
    [[1, 1, 1, 1, 1, 0], [0, 1, -1, 2, -2, 0], [0, 1, 1, 4, 4, 0], [0, 1, -1, 8, -8, 1]], dtype=torch.float64
)


def bf16(t):
    return t.float().to(torch.bfloat16).double()


def run(C, H, W):
    x = torch.relu(torch.randn(1, C, H, W, dtype=torch.float64))
    g = torch.randn(C, C, 3, 3, dtype=torch.float64) / math.sqrt(9 * C)
    exact = torch.nn.functional.conv2d(x, g, padding=1)
    direct = torch.nn.functional.conv2d(bf16(x), bf16(g), padding=1)
    xp = torch.nn.functional.pad(x, (1, 1 + (4 - W % 4) % 4, 1, 1 + (4 - H % 4) % 4))
    d = xp.unfold(2, 6, 4).unfold(3, 6, 4)[0]  # [C, th, tw, 6, 6]
    V = bf16(Bt @ d @ Bt.T)
    U = bf16(G @ g @ G.T)  # [Co, C, 6, 6]
    M = torch.einsum("ocij,cabij->oabij", U, V)
    Y = At @ M @ At.T  # [Co, th, tw, 4, 4]
    Y = Y.permute(0, 1, 3, 2, 4).reshape(C, Y.shape[1] * 4, Y.shape[2] * 4)[:, :H, :W][None]
    rms = lambda e: float(e.pow(2).mean().sqrt() / exact.pow(2).mean().sqrt())
    return rms(direct - exact), rms(Y - exact)


for C in (24, 48, 64, 128):
    a, b = run(C, 32, 64)
    print(f"{C:4d} channels: bf16 direct {a:.2e}, bf16-product Winograd F(4x4,3x3) {b:.2e}, ratio {b/a:.1f}x")
