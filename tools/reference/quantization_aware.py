"""The network as the engine's int8 plan computes it (engine/src/passes.cpp, plan_int8_convolutions),
in float32 with fake quantization, for quantization-aware fine-tuning (train_lasernet.py train
--quantization-aware M-int8.lnw).

What the engine does and this module repeats, per convolution (batch norm folded into it with its
running statistics, as the engine folds them at load):
- its input is the previous value's u8 / s8 integers times that value's per-channel scales, except
  the first layer's two convolutions, which read the fp32 range image;
- its weights times the input's per-channel scales are quantized symmetrically per output channel
  (scale max |w s| / 127, round to nearest, [-127, 127]; kernels::quantize_conv_weights);
- bias, residual and ReLU in fp32, then the output is quantized to its own scales: u8 after a ReLU,
  s8 otherwise (the 1x1 projections), round to nearest even, clamped to the type;
- except the head: it reads its u8 input dequantized, with fp32 weights, and its output stays fp32.
Rounding is the straight-through estimator: the forward pass rounds, the backward pass takes the
gradient of the identity inside the type's range and 0 where the value was clamped. The scales are
those lasernet-quantize recorded and stay fixed; the weight scales follow the weights, as the
engine derives them at load. Batch norm's statistics stay frozen (the engine folds them), so a
fine-tuned model is the same network at fp32 and bf16. Under torch.autocast (the trainer's
--autocast bf16) the convolutions read bf16: each integer times its scale is rounded to 8
significant bits (within 2^-9 of itself, half a step of a u8 value near 255), and their outputs
too; the rounding to the activation scales is float32.
"""

import json
import struct

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from lasernet_model import AGGREGATION_MODULES, phase_conv_transpose2d

WEIGHT_MAGIC = b"LNWEIGHT"
HEADER_BYTES = 64
TABLE_ENTRY_BYTES = 80
DTYPE_FLOAT32, DTYPE_SCALE_U8, DTYPE_SCALE_S8 = 1, 3, 4


def read_weight_file(path):
    """The configuration, the float32 parameters and the activation scale records of a .lnw file
    (docs/weight-format.md); the engine's reader checks the checksums, this one the structure it
    reads, with an error naming the file and what is wrong."""
    data = open(path, "rb").read()
    if len(data) < HEADER_BYTES or data[:8] != WEIGHT_MAGIC:
        raise ValueError(f"{path}: not a .lnw weight file (magic {data[:8]!r}, expected {WEIGHT_MAGIC!r})")
    version, endian = struct.unpack_from("<II", data, 8)
    if endian != 0x0A0B0C0D or version not in (1, 2):
        raise ValueError(f"{path}: version {version}, endian marker {endian:#x}: expected version 1 or 2, 0x0a0b0c0d")
    config_offset, config_bytes, table, count = struct.unpack_from("<QQQQ", data, 24)
    if table + count * TABLE_ENTRY_BYTES > len(data):
        raise ValueError(
            f"{path}: truncated: a table of {count} entries at {table} needs "
            f"{table + count * TABLE_ENTRY_BYTES} bytes, the file has {len(data)}"
        )
    config = json.loads(data[config_offset : config_offset + config_bytes].decode("utf-8"))
    parameters, scales = {}, {}
    for k in range(count):
        entry = table + TABLE_ENTRY_BYTES * k
        name_length, dtype, rank = struct.unpack_from("<III", data, entry)
        dims = struct.unpack_from("<4Q", data, entry + 16)[:rank]
        data_offset, byte_length, name_offset = struct.unpack_from("<QQQ", data, entry + 48)
        name = data[name_offset : name_offset + name_length].decode("utf-8")
        if data_offset + byte_length > len(data) or byte_length != 4 * int(np.prod(dims, dtype=np.int64)):
            raise ValueError(
                f"{path}: tensor '{name}' (entry {k}): {byte_length} bytes at {data_offset} for dims "
                f"{list(dims)} in a file of {len(data)} bytes"
            )
        values = np.frombuffer(data, np.float32, byte_length // 4, data_offset).reshape(dims).copy()
        if dtype == DTYPE_FLOAT32:
            parameters[name] = torch.from_numpy(values)
        elif dtype in (DTYPE_SCALE_U8, DTYPE_SCALE_S8):
            scales[name] = ("u8" if dtype == DTYPE_SCALE_U8 else "s8", values)
        else:
            raise ValueError(f"{path}: tensor '{name}' (entry {k}) has dtype {dtype}, expected 1, 3 or 4")
    return config, parameters, scales


def load_weights(model, parameters, path):
    """The .lnw parameters into a LaserNet; the file has no num_batches_tracked (nothing else may
    be missing or left over)."""
    missing, unexpected = model.load_state_dict(parameters, strict=False)
    missing = [k for k in missing if not k.endswith("num_batches_tracked")]
    if missing or unexpected:
        raise ValueError(
            f"{path}: parameters do not fit the configuration: missing {missing[:5]}, " f"unexpected {unexpected[:5]}"
        )


def round_straight_through(x):
    return x + (torch.round(x) - x).detach()


class FakeQuantLaserNet(nn.Module):
    """LaserNet `model` run as the int8 plan of the engine runs it with the activation scale
    records `scales` ({value name: ("u8" | "s8", scales)}, read_weight_file's). The parameters
    are `model`'s: training this module trains it. quantize_weights=False leaves the weights
    unquantized, for a study of the activations' share of the error."""

    def __init__(self, model, scales, quantize_weights=True):
        super().__init__()
        self.model = model
        self.quantize_weights = quantize_weights
        self.scales = {}
        for name, (kind, values) in scales.items():
            self.scales[name.split("+")[0]] = (kind, torch.from_numpy(np.asarray(values, np.float32)))

    def activation_scale(self, conv_name, channels):
        if conv_name not in self.scales:
            raise ValueError(
                f"no activation scale for '{conv_name}': the records name "
                f"{sorted(self.scales)[:4]}...; was the file calibrated for another model?"
            )
        kind, values = self.scales[conv_name]
        if values.numel() not in (1, channels):
            raise ValueError(
                f"activation scale of '{conv_name}' has {values.numel()} values, the value has " f"{channels} channels"
            )
        return kind, values.expand(channels) if values.numel() == 1 else values

    def quantize_activation(self, y, conv_name):
        y = y.float()
        kind, s = self.activation_scale(conv_name, y.shape[1])
        s = s.to(y.device, y.dtype).view(1, -1, 1, 1)
        low, high = (0.0, 255.0) if kind == "u8" else (-128.0, 127.0)
        return round_straight_through(torch.clamp(y / s, low, high)) * s, s.view(-1)

    @staticmethod
    def quantize_weight(w, input_scale, output_axis):
        """w times the input's scales, quantized per output channel, divided back: what the u8
        integers of the input are multiplied by, in the input's units."""
        input_axis = 1 - output_axis
        shape = [1] * w.dim()
        shape[input_axis] = -1
        s = input_scale.view(shape)
        scaled = w * s
        reduce = [d for d in range(w.dim()) if d != output_axis]
        step = (scaled.detach().abs().amax(dim=reduce, keepdim=True) / 127).clamp_min(torch.finfo(w.dtype).tiny)
        return torch.clamp(round_straight_through(scaled / step), -127, 127) * step / s

    def conv(self, name, conv, bn, x, x_scale, relu, residual=None, upsampling=None, quantize_output=True):
        """upsampling: None for a convolution; for a transposed one, how the trainer runs it
        (AggregationModule.phase_upsampling: "phase" or "transposed")."""
        transposed = upsampling is not None
        if bn is not None:
            gain = bn.weight / torch.sqrt(bn.running_var + bn.eps)
            bias = bn.bias - bn.running_mean * gain
            w = conv.weight * (gain.view(1, -1, 1, 1) if transposed else gain.view(-1, 1, 1, 1))
        else:
            w, bias = conv.weight, conv.bias
        if x_scale is not None and self.quantize_weights:
            w = self.quantize_weight(w, x_scale, 1 if transposed else 0)
        if transposed:
            if upsampling == "phase":
                y = phase_conv_transpose2d(x, w, conv.stride, conv.padding, conv.output_padding)
                y = y + bias.view(1, -1, 1, 1)
            else:
                y = F.conv_transpose2d(x, w, bias, conv.stride, conv.padding, conv.output_padding)
        else:
            y = F.conv2d(x, w, bias, conv.stride, conv.padding)
        if residual is not None:
            y = y + residual
        if relu:
            y = torch.relu(y)
        if not quantize_output:
            return y, None
        return self.quantize_activation(y, name)

    def block(self, prefix, block, x, x_scale):
        y, y_scale = self.conv(prefix + ".conv1", block.conv1, block.bn1, x, x_scale, True)
        skip = x
        if block.has_projection:
            skip, _ = self.conv(prefix + ".skip_conv", block.skip_conv, block.skip_bn, x, x_scale, False)
        return self.conv(prefix + ".conv2", block.conv2, block.bn2, y, y_scale, True, residual=skip)

    def stack(self, prefix, blocks, x, x_scale):
        for i, block in enumerate(blocks):
            x, x_scale = self.block(f"{prefix}.blocks.{i}", block, x, x_scale)
        return x, x_scale

    def aggregate(self, name, module, fine, coarse):
        (f, f_scale), (c, c_scale) = fine, coarse
        upsampling = "phase" if module.phase_upsampling else "transposed"
        up, up_scale = self.conv(
            f"aggregate_{name}.up", module.up, module.up_bn, c, c_scale, True, upsampling=upsampling
        )
        up = up[:, :, : f.shape[2], : f.shape[3]]
        # The concatenation keeps each input's integers and scales (the engine writes it in place).
        return self.stack(f"aggregate_{name}", module.blocks, torch.cat([f, up], 1), torch.cat([f_scale, up_scale]))

    def forward(self, x):
        m = self.model
        levels = {"1a": self.stack("extract_1a", m.extract_1a.blocks, x, None)}
        levels["2a"] = self.stack("extract_2a", m.extract_2a.blocks, *levels["1a"])
        levels["3a"] = self.stack("extract_3a", m.extract_3a.blocks, *levels["2a"])
        for name, fine, coarse in AGGREGATION_MODULES:
            levels[name] = self.aggregate(name, getattr(m, "aggregate_" + name), levels[fine], levels[coarse])
        return self.conv("head", m.head, None, levels["1c"][0], None, False, quantize_output=False)[0]
