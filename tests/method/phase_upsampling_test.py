"""The trainer's up-sampling (lasernet_model.phase_conv_transpose2d: one ordinary convolution per
output phase, interleaved) against nn.ConvTranspose2d, values and gradients, for the up-sampling
kernels and strides a configuration can give (upsample_padding's rule).

In float64 both sum the same products in another order: the differences are round-off, about
1e-15 of sums of at most 6 x 4 x 4 = 96 products of order 1, so 1e-12 leaves three orders of
magnitude; a tap put on the wrong phase or offset moves them by O(1).
"""

import torch

from lasernet_model import LaserNet, phase_conv_transpose2d, upsample_padding


TOLERANCE = 1e-12


def test_phase_upsampling():
    torch.manual_seed(0)
    failures = []
    cases = [
        ((1, 4), (1, 2)),
        ((4, 4), (2, 2)),
        ((1, 3), (1, 1)),
        ((3, 5), (1, 1)),
        ((2, 6), (2, 3)),
        ((1, 5), (1, 3)),
        ((1, 2), (1, 2)),
    ]
    for kernel, stride in cases:
        (ph, oph), (pw, opw) = upsample_padding(kernel[0], stride[0]), upsample_padding(kernel[1], stride[1])
        up = torch.nn.ConvTranspose2d(
            6, 5, kernel, stride=stride, padding=(ph, pw), output_padding=(oph, opw), bias=False
        ).double()
        x = torch.randn(2, 6, 7, 9, dtype=torch.float64, requires_grad=True)
        expected = up(x)
        got = phase_conv_transpose2d(x, up.weight, up.stride, up.padding, up.output_padding)
        direction = torch.randn_like(expected)
        grads_expected = torch.autograd.grad((expected * direction).sum(), [x, up.weight])
        grads_got = torch.autograd.grad((got * direction).sum(), [x, up.weight])
        errors = [float((got - expected).abs().max())] + [
            float((a - b).abs().max()) for a, b in zip(grads_got, grads_expected)
        ]
        ok = got.shape == expected.shape and max(errors) <= TOLERANCE
        print(
            ("ok    " if ok else "FAIL  ") + f"kernel {kernel} stride {stride}: output {tuple(got.shape)}, max |diff| "
            f"value {errors[0]:.1e}, d/dx {errors[1]:.1e}, d/dweight {errors[2]:.1e}"
        )
        if not ok:
            failures.append(kernel)
    # The whole network, both ways, on the same weights: the switch changes nothing but speed.
    config = {
        "input": {"channels": 5, "height": 4, "width": 24},
        "modules": {n: {"width": 4, "blocks": 1} for n in ("1a", "2a", "3a", "1b", "2b", "1c")},
        "downsample_stride": [1, 2],
        "upsample_kernel": [1, 4],
        "head": {"classes": ["vehicle"], "components": [1]},
    }
    model = LaserNet(config).double().eval()
    x = torch.randn(1, 5, 4, 23, dtype=torch.float64)
    with torch.no_grad():
        reference = model(x)
        for m in model.modules():
            if hasattr(m, "phase_upsampling"):
                m.phase_upsampling = True
        phased = model(x)
    error = float((phased - reference).abs().max())
    ok = error <= TOLERANCE
    print(
        ("ok    " if ok else "FAIL  ")
        + f"LaserNet with phase up-sampling, 4x23 input (crops cut a column): max |diff| {error:.1e}"
    )
    if not ok:
        failures.append("network")
    assert not failures, f"{len(failures)} failure(s): {failures}"
