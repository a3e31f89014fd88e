"""The PyTorch reference LaserNet: the network of ../../../shared/docs/lasernet.md, driven by the
JSON model configuration that the engine reads too (see docs/model-config.md). Its state_dict names
are the canonical parameter names of the weight file."""

import json

import torch
from torch import nn

EXTRACTION_MODULES = ("1a", "2a", "3a")
# (module, fine input, coarse input): each aggregation up-samples the coarse input to the fine one.
AGGREGATION_MODULES = (("1b", "1a", "2a"), ("2b", "2a", "3a"), ("1c", "1b", "2b"))
VALUES_PER_COMPONENT = 8  # dx, dy, cos, sin, l, w, log-scale, mixture-weight logit


def load_config(path):
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def detector_config(config):
    """What `lasernet-convert --onnx --config` takes for this model: the configuration without the
    network's layout (the ONNX graph replaces it; docs/model-config.md)."""
    layout = ("modules", "downsample_stride", "upsample_kernel", "batch_norm_eps")
    return {k: v for k, v in config.items() if k not in layout}


def head_channels(config):
    head = config["head"]
    return len(head["classes"]) + 1 + VALUES_PER_COMPONENT * sum(head["components"])


def upsample_padding(kernel, stride):
    """Padding and output padding that make a transposed convolution multiply the size by stride:
    (n - 1) * s - 2 p + k + op = s * n. The engine derives them with the same rule."""
    excess = kernel - stride
    pad = (excess + 1) // 2
    return pad, 2 * pad - excess


class ResidualBlock(nn.Module):
    def __init__(self, in_channels, out_channels, stride, eps):
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, out_channels, 3, stride=stride, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(out_channels, eps=eps)
        self.conv2 = nn.Conv2d(out_channels, out_channels, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(out_channels, eps=eps)
        self.has_projection = tuple(stride) != (1, 1) or in_channels != out_channels
        if self.has_projection:
            self.skip_conv = nn.Conv2d(in_channels, out_channels, 1, stride=stride, bias=False)
            self.skip_bn = nn.BatchNorm2d(out_channels, eps=eps)

    def forward(self, x):
        y = torch.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        skip = self.skip_bn(self.skip_conv(x)) if self.has_projection else x
        return torch.relu(y + skip)


def residual_stack(in_channels, width, blocks, first_stride, eps):
    layers = []
    for i in range(blocks):
        layers.append(ResidualBlock(in_channels if i == 0 else width, width, first_stride if i == 0 else (1, 1), eps))
    return nn.Sequential(*layers)


class ExtractionModule(nn.Module):
    def __init__(self, in_channels, width, blocks, stride, eps):
        super().__init__()
        self.blocks = residual_stack(in_channels, width, blocks, stride, eps)

    def forward(self, x):
        return self.blocks(x)


def phase_conv_transpose2d(x, weight, stride, padding, output_padding):
    """conv_transpose2d(x, weight, stride, padding, output_padding) computed as one ordinary
    convolution with stride_h x stride_w times the output channels, one group per output phase
    (row mod stride_h, column mod stride_w), whose outputs are interleaved. The same sums, in
    another order: Debian's PyTorch runs transposed convolutions on a slow reference path
    (slow_conv_transpose2d, 60% of a training step for 3 of 33 layers) and ordinary ones through
    oneDNN. Only for the up-sampling here: output exactly stride times the input."""
    n, _, h, w = x.shape
    cin, cout, kh, kw = weight.shape
    axes = []
    for k, s, p, op, size in (
        (kh, stride[0], padding[0], output_padding[0], h),
        (kw, stride[1], padding[1], output_padding[1], w),
    ):
        if (size - 1) * s - 2 * p + k + op != s * size:
            raise ValueError("phase_conv_transpose2d needs an output of exactly stride x the input")
        # Output r + s m takes input m + d from kernel tap k = r + p - s d.
        taps = [(r, d, r + p - s * d) for r in range(s) for d in range(-k, k + 1) if 0 <= r + p - s * d < k]
        low, high = min(d for _, d, _ in taps), max(d for _, d, _ in taps)
        axes.append((s, taps, low, high))
    (sh, taps_h, low_h, high_h), (sw, taps_w, low_w, high_w) = axes
    rows, cols = high_h - low_h + 1, high_w - low_w + 1
    transposed = weight.transpose(0, 1)  # [cout, cin, kh, kw]
    zero = weight.new_zeros(cout, cin)
    phases = []
    for rh in range(sh):
        for rw in range(sw):
            grid = [[zero] * cols for _ in range(rows)]
            for r, d, k in taps_h:
                if r != rh:
                    continue
                for c, e, j in taps_w:
                    if c == rw:
                        grid[d - low_h][e - low_w] = transposed[:, :, k, j]
            phases.append(torch.stack([torch.stack(row, -1) for row in grid], -2))  # [cout, cin, rows, cols]
    kernel = torch.cat(phases, 0)
    padded = nn.functional.pad(x, (-low_w, high_w, -low_h, high_h))
    y = nn.functional.conv2d(padded, kernel)  # [n, sh * sw * cout, h, w]
    return y.reshape(n, sh, sw, cout, h, w).permute(0, 3, 4, 1, 5, 2).reshape(n, cout, h * sh, w * sw)


class AggregationModule(nn.Module):
    # True: the up-sampling runs as phase_conv_transpose2d (the trainer's choice, for speed);
    # False: as nn.ConvTranspose2d, which is what torch.onnx.export then writes.
    phase_upsampling = False

    def __init__(self, fine_channels, coarse_channels, width, blocks, stride, kernel, eps):
        super().__init__()
        pad_h, out_pad_h = upsample_padding(kernel[0], stride[0])
        pad_w, out_pad_w = upsample_padding(kernel[1], stride[1])
        self.up = nn.ConvTranspose2d(
            coarse_channels,
            width,
            tuple(kernel),
            stride=tuple(stride),
            padding=(pad_h, pad_w),
            output_padding=(out_pad_h, out_pad_w),
            bias=False,
        )
        self.up_bn = nn.BatchNorm2d(width, eps=eps)
        self.blocks = residual_stack(fine_channels + width, width, blocks, (1, 1), eps)

    def forward(self, fine, coarse):
        if self.phase_upsampling:
            up = phase_conv_transpose2d(coarse, self.up.weight, self.up.stride, self.up.padding, self.up.output_padding)
        else:
            up = self.up(coarse)
        up = torch.relu(self.up_bn(up))
        # An odd fine size has no exact multiple: the up-sampled map is cropped to the fine one.
        up = up[:, :, : fine.shape[2], : fine.shape[3]]
        return self.blocks(torch.cat([fine, up], dim=1))


class LaserNet(nn.Module):
    def __init__(self, config):
        super().__init__()
        self.config = config
        modules = config["modules"]
        stride = tuple(config["downsample_stride"])
        kernel = tuple(config["upsample_kernel"])
        eps = float(config.get("batch_norm_eps", 1e-5))
        in_channels = config["input"]["channels"]
        self.extract_1a = ExtractionModule(in_channels, modules["1a"]["width"], modules["1a"]["blocks"], (1, 1), eps)
        self.extract_2a = ExtractionModule(
            modules["1a"]["width"], modules["2a"]["width"], modules["2a"]["blocks"], stride, eps
        )
        self.extract_3a = ExtractionModule(
            modules["2a"]["width"], modules["3a"]["width"], modules["3a"]["blocks"], stride, eps
        )
        for name, fine, coarse in AGGREGATION_MODULES:
            setattr(
                self,
                "aggregate_" + name,
                AggregationModule(
                    modules[fine]["width"],
                    modules[coarse]["width"],
                    modules[name]["width"],
                    modules[name]["blocks"],
                    stride,
                    kernel,
                    eps,
                ),
            )
        self.head = nn.Conv2d(modules["1c"]["width"], head_channels(config), 1)

    def features(self, x):
        """The finest extraction level and the last aggregation, (1a, 1c): what a variant with
        other skip connections into its head builds on."""
        f1a = self.extract_1a(x)
        f2a = self.extract_2a(f1a)
        f3a = self.extract_3a(f2a)
        f1b = self.aggregate_1b(f1a, f2a)
        f2b = self.aggregate_2b(f2a, f3a)
        return f1a, self.aggregate_1c(f1b, f2b)

    def forward(self, x):
        return self.head(self.features(x)[1])


def randomize(model, seed):
    """Random weights and non-trivial batch-norm statistics, so that folding is really exercised."""
    generator = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for module in model.modules():
            if isinstance(module, (nn.Conv2d, nn.ConvTranspose2d)):
                fan_in = (
                    module.weight[0].numel()
                    if isinstance(module, nn.Conv2d)
                    else module.weight.shape[0] * module.weight[0, 0].numel()
                )
                module.weight.copy_(torch.randn(module.weight.shape, generator=generator) * (1.0 / fan_in) ** 0.5)
                if module.bias is not None:
                    module.bias.copy_(torch.randn(module.bias.shape, generator=generator) * 0.1)
            elif isinstance(module, nn.BatchNorm2d):
                n = module.num_features
                module.weight.copy_(0.5 + torch.rand(n, generator=generator))
                module.bias.copy_(torch.randn(n, generator=generator) * 0.2)
                module.running_mean.copy_(torch.randn(n, generator=generator) * 0.5)
                module.running_var.copy_(0.5 + 1.5 * torch.rand(n, generator=generator))
                module.num_batches_tracked.fill_(int(torch.randint(1, 1000, (1,), generator=generator)))
    return model


def decode(head, xy, config):
    """The detector's decoding of raw head values, written with torch ops as the independent twin
    of detector/src/head_decoder.cpp. head: [head_channels, N] for N pixels, xy: [N, 2] the points
    they hold. Returns class probabilities [N, classes + 1] (softmax, background first) and, for
    every class and component in head order, [N, components, 7]: centre x, centre y, heading,
    length, width, sigma and mixture weight (softmax over the class's components)."""
    classes = len(config["head"]["classes"])
    probabilities = torch.softmax(head[: classes + 1].T, dim=1)
    theta = torch.atan2(xy[:, 1], xy[:, 0])
    cos_t, sin_t = torch.cos(theta), torch.sin(theta)
    decoded = []
    channel = classes + 1
    for k in config["head"]["components"]:
        values = head[channel : channel + VALUES_PER_COMPONENT * k].reshape(k, VALUES_PER_COMPONENT, -1)
        dx, dy, wx, wy, length, width, log_scale, weight = values.unbind(1)
        centre_x = xy[:, 0] + cos_t * dx - sin_t * dy
        centre_y = xy[:, 1] + sin_t * dx + cos_t * dy
        heading = theta + torch.atan2(wy, wx)
        mixture = torch.softmax(weight, dim=0)
        decoded.append(
            torch.stack(
                [centre_x, centre_y, heading, length.abs(), width.abs(), torch.exp(log_scale), mixture], -1
            ).permute(1, 0, 2)
        )
        channel += VALUES_PER_COMPONENT * k
    return probabilities, torch.cat(decoded, dim=1)
