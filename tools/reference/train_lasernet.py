#!/usr/bin/python3
"""Trains the reference LaserNet on lasernet-sim sequences (CPU, Debian's python3-torch).

  train_lasernet.py prepare --bin BUILD/tools --data DIR --config C.json --seeds 1-12 [--sweeps 30]
                            [--vehicles N] [--bikes N] [--pedestrians N]
  train_lasernet.py train   --data DIR --config C.json --out RUN_DIR --box-loss nll|kl|kl-heuristic
                            [--label-scale B] [--uncertainty-file F] [--minutes M] [--steps N] [--stop-at-step K]
                            [--schedule constant|cosine] [--class-weights W0,W1,..] [--box-average pixels|classes]
                            [--corner-symmetry KIND|CLASS=KIND,..] [--threads T] [--seed S] [--resume]
                            [--batch B] [--accumulate A] [--device cpu|cuda] [--autocast bf16] [--channels-last]
                            [--upsampling phase|transposed] [--keep-epochs] [--quantization-aware M-int8.lnw]
                            [--init-weights M.lnw] [--warmup N] [--lr R]
  torchrun --nproc_per_node N train_lasernet.py train ...   (the same, data-parallel over N processes)

prepare: simulates each seed's sequence, runs lasernet-label-uncertainty (the heuristic label
scales) and lasernet-project (the C++ projection, so training sees the engine's inputs).
--vehicles/--bikes/--pedestrians set the actors per scene (lasernet-sim's defaults 12/4/6, which
every held-out set uses); more of a rare class gives its boxes more examples per step.
train: focal loss (gamma 2) on the classes of occupied pixels; for pixels inside a label, the box
loss of the component closest to the label (NLL, KL with a constant --label-scale, or KL with
the heuristic's per-label scale) on the 8 corner coordinates, and the mixture-weight
cross-entropy towards that component. Adam; checkpoints (torch.save, with the config) every
epoch into RUN_DIR/checkpoint.pt, resumable; stops after --minutes or once the run has taken
--steps optimizer steps in all, whichever comes first (a step budget makes runs that share a
machine comparable). --stop-at-step K ends this sitting at step K with its checkpoint while the
rate schedule still plans --steps, so that a run is split into sittings at a chosen step rather
than wherever the clock falls.
--quantization-aware M-int8.lnw starts from that file's weights and trains the network as the
engine's int8 plan computes it with the file's activation scales (quantization_aware.py: fake
quantization, straight-through rounding, batch norm frozen), so that the int8 network keeps more
of the fp32 network's detections; convert the result and calibrate it again with lasernet-quantize.
--init-weights M.lnw starts plain training from a converted model's network with a fresh
optimizer (a shipped model whose checkpoint is gone can go on training); --warmup N ramps the
rate over the first N steps, since a fresh Adam's first updates move every weight by about the
full rate.

One optimizer step takes a global batch of B x A x N samples: B per micro-batch, A micro-batches
accumulated per process (--accumulate), N processes. Started by torchrun (WORLD_SIZE > 1), the
processes form a torch.distributed group (gloo on CPUs, NCCL with --device cuda) and the model is
wrapped in DistributedDataParallel, which averages the gradients: process r takes micro-batches
r A .. r A + A - 1 of each global batch, so N processes compute what one process accumulating
over N x A micro-batches computes, up to the order of the gradient sums. Batch norm keeps each
process's statistics (PyTorch 1.13's SyncBatchNorm runs only on GPUs): the running statistics
saved are rank 0's. Only rank 0 writes the log and checkpoints; a resumed run reads them on every
rank. Every epoch takes the same whole number of global batches on every process; samples beyond
the last whole global batch wait for the next epoch's shuffle.
"""

import argparse
import contextlib
import glob
import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import torch
import torch.distributed as dist

from lasernet_losses import focal_loss, laplace_kl, laplace_nll
from lasernet_model import VALUES_PER_COMPONENT, AggregationModule, LaserNet, randomize
from quantization_aware import FakeQuantLaserNet, load_weights, read_weight_file
from seed_ranges import seeds_of


def command_prepare(args):
    scene = {name: getattr(args, name) for name in ("vehicles", "bikes", "pedestrians")}
    for seed in seeds_of(args.seeds):
        sequence = os.path.join(args.data, f"seq{seed:03d}")
        # A sequence prepared before is kept, so it must be the scene asked for now; sequences
        # without a record were prepared with the simulator's defaults.
        record = os.path.join(sequence, "scene.json")
        if os.path.exists(os.path.join(sequence, "images")):
            before = json.load(open(record)) if os.path.exists(record) else {name: None for name in scene}
            if before != scene:
                sys.exit(
                    f"train_lasernet.py: {sequence} was prepared with actors {before} (None: the simulator's "
                    f"default), not {scene}; use another --data folder"
                )
            continue
        actors = [item for name, count in scene.items() if count is not None for item in (f"--{name}", str(count))]
        subprocess.run(
            [
                os.path.join(args.bin, "sim", "lasernet-sim"),
                "--out",
                sequence,
                "--sweeps",
                str(args.sweeps),
                "--seed",
                str(seed),
            ]
            + actors,
            check=True,
        )
        subprocess.run(
            [os.path.join(args.bin, "label_uncertainty", "lasernet-label-uncertainty"), "--sequence", sequence],
            check=True,
            capture_output=True,
        )
        subprocess.run(
            [
                os.path.join(args.bin, "project", "lasernet-project"),
                "--config",
                args.config,
                "--sweeps",
                os.path.join(sequence, "sweeps"),
                "--out",
                os.path.join(sequence, "images"),
            ],
            check=True,
        )
        json.dump(scene, open(record, "w"))


def pixel_targets(points, labels, scales, classes):
    """Class index per pixel (0 background) and, for pixels inside an annotated label, that label's
    box (cx, cy, heading, l, w) and heuristic scale."""
    h, w = points.shape[1:]
    x, y = points[0].reshape(-1), points[1].reshape(-1)
    occupied = (x != 0) | (y != 0)
    cls = np.zeros(h * w, dtype=np.int64)
    box = np.zeros((h * w, 5), dtype=np.float32)
    scale = np.zeros(h * w, dtype=np.float32)
    for o in labels["objects"]:
        if o["class"] not in classes:
            continue
        b = o["label_sensor"]
        c, s = math.cos(b["heading"]), math.sin(b["heading"])
        dx, dy = x - b["center"][0], y - b["center"][1]
        inside = occupied & (np.abs(c * dx + s * dy) <= b["length"] / 2) & (np.abs(-s * dx + c * dy) <= b["width"] / 2)
        cls[inside] = classes.index(o["class"]) + 1
        box[inside] = [b["center"][0], b["center"][1], b["heading"], b["length"], b["width"]]
        scale[inside] = scales.get((labels["sweep"], o["track"]), 0.0)
    return occupied.reshape(h, w), cls.reshape(h, w), box.reshape(h, w, 5), scale.reshape(h, w)


def load_split(data, config, uncertainty_file="label_uncertainty.json"):
    classes = config["head"]["classes"]
    samples = []
    for sequence in sorted(glob.glob(os.path.join(data, "seq*"))):
        scales = {
            (r["sweep"], r["track"]): r["label_scale"]
            for r in json.load(open(os.path.join(sequence, uncertainty_file)))
        }
        for image_path in sorted(glob.glob(os.path.join(sequence, "images", "*.image.npy"))):
            name = os.path.basename(image_path).split(".")[0]
            points = np.load(os.path.join(sequence, "images", name + ".points.npy"))
            labels = json.load(open(os.path.join(sequence, "labels", name + ".json")))
            occupied, cls, box, scale = pixel_targets(points, labels, scales, classes)
            samples.append(
                {
                    "image": np.load(image_path),
                    "xy": points[:2],
                    "occupied": occupied,
                    "cls": cls,
                    "box": box,
                    "scale": scale,
                }
            )
    return samples


def corners(cx, cy, heading, length, width):
    c, s = torch.cos(heading), torch.sin(heading)
    out = []
    for a, b in ((0.5, 0.5), (0.5, -0.5), (-0.5, -0.5), (-0.5, 0.5)):
        out += [cx + c * a * length - s * b * width, cy + s * a * length + c * b * width]
    return torch.stack(out, -1)


# A box's four corners may be listed from any of them: "none" keeps the label's order (front-left
# first), "half-turn" also accepts it turned by 180 deg, "quarter-turn" by any multiple of 90 deg.
# With the order fixed, a pixel that cannot tell front from back (a pedestrian, a bike seen end-on)
# lowers its corner loss by shrinking the box towards its centre; with the symmetry it need not.
# Quarter-turns have a trap of their own for an elongated box whose heading the network has not yet
# learnt: where the prediction lies near 45 deg off, the closest listing flips between the label's
# length and its width, and the size that costs least under both is the square between them.
CORNER_SHIFTS = {"none": (0,), "half-turn": (0, 2), "quarter-turn": (0, 1, 2, 3)}


def parse_corner_symmetry(text, classes):
    """One key of CORNER_SHIFTS for every class, or CLASS=KEY,... naming each class once."""
    if "=" not in text:
        if text not in CORNER_SHIFTS:
            raise ValueError(f"unknown corner symmetry '{text}' (one of {', '.join(sorted(CORNER_SHIFTS))})")
        return [text] * len(classes)
    chosen = {}
    for item in text.split(","):
        name, _, key = item.partition("=")
        if name not in classes:
            raise ValueError(f"corner symmetry for unknown class '{name}' (classes: {', '.join(classes)})")
        if name in chosen:
            raise ValueError(f"corner symmetry for class '{name}' given twice")
        if key not in CORNER_SHIFTS:
            raise ValueError(
                f"unknown corner symmetry '{key}' for class '{name}' " f"(one of {', '.join(sorted(CORNER_SHIFTS))})"
            )
        chosen[name] = key
    missing = [c for c in classes if c not in chosen]
    if missing:
        raise ValueError(f"no corner symmetry for class(es) {', '.join(missing)}")
    return [chosen[c] for c in classes]


def losses(
    model_out, batch, config, box_loss, label_scale, class_weights=None, box_average="pixels", corner_symmetry="none"
):
    """class_weights: the focal loss's weight per true class (background first), None for 1 each.
    box_average "classes" gives each class present in the batch an equal share of the box and
    mixture losses, so the rare classes' few pixels are not swamped by the vehicles'.
    corner_symmetry: a key of CORNER_SHIFTS, or a list of keys, one per class; the box loss takes
    the label's listing closest to the prediction."""
    classes = len(config["head"]["classes"])
    symmetry_of_class = [corner_symmetry] * classes if isinstance(corner_symmetry, str) else corner_symmetry
    occupied = batch["occupied"]
    logits = model_out[:, : classes + 1].permute(0, 2, 3, 1)[occupied]
    cls = batch["cls"][occupied]
    per_pixel = focal_loss(logits, cls, 2.0)
    if class_weights is not None:
        per_pixel = per_pixel * torch.as_tensor(class_weights, dtype=per_pixel.dtype, device=per_pixel.device)[cls]
    focal = per_pixel.mean()
    positive = occupied & (batch["cls"] > 0)
    if not bool(positive.any()):
        return focal, focal * 0, focal * 0
    xy = batch["xy"].permute(0, 2, 3, 1)[positive]
    theta = torch.atan2(xy[:, 1], xy[:, 0])
    cos_t, sin_t = torch.cos(theta), torch.sin(theta)
    target = batch["box"][positive]
    target_corners = corners(target[:, 0], target[:, 1], target[:, 2], target[:, 3], target[:, 4])
    pixel_class = batch["cls"][positive] - 1
    box_terms, mixture_terms = [], []
    channel = classes + 1
    for c, k in enumerate(config["head"]["components"]):
        values = model_out[:, channel : channel + VALUES_PER_COMPONENT * k].permute(0, 2, 3, 1)[positive]
        values = values.reshape(-1, k, VALUES_PER_COMPONENT)
        mine = pixel_class == c
        channel += VALUES_PER_COMPONENT * k
        if not bool(mine.any()):
            continue
        v, ct, st, p = values[mine], cos_t[mine, None], sin_t[mine, None], xy[mine]
        cx = p[:, 0:1] + ct * v[..., 0] - st * v[..., 1]
        cy = p[:, 1:2] + st * v[..., 0] + ct * v[..., 1]
        heading = theta[mine, None] + torch.atan2(v[..., 3], v[..., 2])
        predicted = corners(cx, cy, heading, v[..., 4].abs(), v[..., 5].abs())  # [n, k, 8]
        sigma = torch.exp(v[..., 6].clamp(-6, 4))
        # The same box, its corners listed from each corner the symmetry allows as the first.
        labelings = torch.stack(
            [
                target_corners[mine].reshape(-1, 4, 2).roll(-shift, 1).reshape(-1, 8)
                for shift in CORNER_SHIFTS[symmetry_of_class[c]]
            ],
            1,
        )  # [n, shifts, 8]
        distance, labeling = (predicted[:, :, None] - labelings[:, None]).abs().sum(-1).min(2)  # [n, k]
        best = distance.argmin(1)
        rows = torch.arange(len(best), device=best.device)
        chosen = predicted[rows, best]
        chosen_sigma = sigma[rows, best][:, None].expand_as(chosen)
        y = labelings[rows, labeling[rows, best]]
        if box_loss == "nll":
            term = laplace_nll(y, chosen, chosen_sigma)
        else:
            b = batch["scale"][positive][mine] if box_loss == "kl-heuristic" else torch.full_like(y[:, 0], label_scale)
            term = laplace_kl(y, chosen, b[:, None].expand_as(y), chosen_sigma)
        box_terms.append(term.sum(-1))
        if k > 1:
            mixture_terms.append(torch.nn.functional.cross_entropy(v[..., 7], best, reduction="none"))
    if box_average == "classes":
        box = torch.stack([t.mean() for t in box_terms]).mean() if box_terms else focal * 0
        mixture = torch.stack([t.mean() for t in mixture_terms]).mean() if mixture_terms else focal * 0
    else:
        box = torch.cat(box_terms).mean() if box_terms else focal * 0
        mixture = torch.cat(mixture_terms).mean() if mixture_terms else focal * 0
    return focal, box, mixture


def to_batch(samples, device="cpu"):
    return {key: torch.from_numpy(np.stack([s[key] for s in samples])).to(device) for key in samples[0]}


class Workers:
    """This process's place in a torchrun group (rank 0 of 1 when started alone)."""

    def __init__(self, device):
        self.world = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        self.local_rank = int(os.environ.get("LOCAL_RANK", "0"))
        self.device = torch.device(device if device == "cpu" else f"cuda:{self.local_rank}")
        if self.world > 1:
            dist.init_process_group("nccl" if device == "cuda" else "gloo")
        if device == "cuda":
            torch.cuda.set_device(self.device)
        # One tensor for every stop decision. A fresh one per broadcast would have its last
        # reference dropped on gloo's worker thread, which then waits for the GIL while the main
        # thread, holding it, joins that thread in the process group's destructor: PyTorch 1.13
        # deadlocks at exit that way (seen here about one run in three).
        self.stop_flag = torch.zeros(1)

    def agree_to_stop(self, stop):
        """Rank 0's decision, on every process, so that all stop after the same step."""
        if self.world == 1:
            return stop
        self.stop_flag.fill_(float(stop))
        dist.broadcast(self.stop_flag, 0)
        return bool(self.stop_flag.item())

    @property
    def main(self):
        return self.rank == 0

    def wrap(self, model):
        if self.world == 1:
            return model
        # Buffers are not broadcast: each process keeps its own batch-norm statistics (see above).
        device_ids = [self.local_rank] if self.device.type == "cuda" else None
        return torch.nn.parallel.DistributedDataParallel(model, device_ids=device_ids, broadcast_buffers=False)

    def close(self):
        if self.world > 1:
            dist.destroy_process_group()


def save_model(model, config, path):
    """What lasernet-convert takes: the state dict, contiguous (--channels-last leaves the weights
    strided, and converters expect C order), with the configuration."""
    state = {k: v.cpu().contiguous() for k, v in model.state_dict().items()}
    torch.save({"state_dict": state, "config": json.dumps(config)}, path)


def start_from_converted(model, path, option, config=None, config_path=None):
    """Loads the network of the converted model `path` (named by `option` in errors) into `model`
    and returns its activation scale records. With `config`, the file's configuration must be it
    but for 'postprocess', checked first so that another network is named rather than a tensor."""
    try:
        weight_config, parameters, activation_scales = read_weight_file(path)
    except (OSError, ValueError) as error:
        sys.exit(f"train_lasernet.py: {option}: {error}")
    if config is not None:
        differing = sorted(
            key
            for key in set(weight_config) | set(config)
            if key != "postprocess" and weight_config.get(key) != config.get(key)
        )
        if differing:
            sys.exit(
                f"train_lasernet.py: {option}: {path} was converted with another configuration than "
                f"{config_path}: they differ in {', '.join(differing)} (only 'postprocess' may differ)"
            )
    try:
        load_weights(model, parameters, path)
    except (RuntimeError, ValueError) as error:
        sys.exit(f"train_lasernet.py: {option}: {error}")
    return activation_scales


def command_train(args):
    config = json.load(open(args.config))
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    workers = Workers(args.device)
    samples = load_split(args.data, config, args.uncertainty_file)
    class_weights = None
    if args.class_weights:
        class_weights = [float(w) for w in args.class_weights.split(",")]
        expected = 1 + len(config["head"]["classes"])
        if len(class_weights) != expected or min(class_weights) <= 0:
            sys.exit(
                f"train_lasernet.py: --class-weights needs {expected} positive weights (background, "
                f"{', '.join(config['head']['classes'])}), got '{args.class_weights}'"
            )
    try:
        corner_symmetry = parse_corner_symmetry(args.corner_symmetry, config["head"]["classes"])
    except ValueError as error:
        sys.exit(f"train_lasernet.py: --corner-symmetry: {error}")
    if args.accumulate < 1 or args.batch < 1:
        sys.exit("train_lasernet.py: --batch and --accumulate must be at least 1")
    if args.warmup < 0:
        sys.exit(f"train_lasernet.py: --warmup is a number of steps, at least 0, not {args.warmup}")
    global_batch = args.batch * args.accumulate * workers.world
    if global_batch > len(samples):
        sys.exit(
            f"train_lasernet.py: a global batch of {global_batch} samples (batch x accumulate x processes) "
            f"is more than the {len(samples)} samples of {args.data}"
        )
    model = randomize(LaserNet(config), args.seed)
    activation_scales = None
    if args.init_weights and args.quantization_aware:
        sys.exit(
            "train_lasernet.py: --init-weights and --quantization-aware both name the weights to start from; "
            "give one"
        )
    if args.init_weights:
        start_from_converted(model, args.init_weights, "--init-weights", config, args.config)
    if args.quantization_aware:
        activation_scales = start_from_converted(model, args.quantization_aware, "--quantization-aware")
        if not activation_scales:
            sys.exit(
                f"train_lasernet.py: --quantization-aware: {args.quantization_aware} has no activation scales "
                "(calibrate it with lasernet-quantize first)"
            )
    model = model.to(workers.device)
    for module in model.modules():
        if isinstance(module, AggregationModule):
            module.phase_upsampling = args.upsampling == "phase"
    if args.channels_last:
        model = model.to(memory_format=torch.channels_last)
    optimizer = torch.optim.Adam(model.parameters(), lr=args.lr)
    if args.schedule == "cosine" and args.steps is None:
        sys.exit("train_lasernet.py: --schedule cosine needs --steps, the length of the schedule")
    os.makedirs(args.out, exist_ok=True)
    checkpoint_path = os.path.join(args.out, "checkpoint.pt")
    epoch, step = 0, 0
    if args.resume and os.path.exists(checkpoint_path):
        state = torch.load(checkpoint_path, map_location=workers.device)
        model.load_state_dict(state["state_dict"])
        optimizer.load_state_dict(state["optimizer"])
        epoch, step = state["epoch"], state["step"]
        if workers.main:
            print(f"resumed at epoch {epoch}, step {step}")
    network = model
    if activation_scales is not None:
        try:
            network = FakeQuantLaserNet(model, activation_scales)
            # One pass now, so that a convolution without a record is named before training starts.
            with torch.no_grad():
                network(
                    torch.zeros(
                        1,
                        config["input"]["channels"],
                        config["input"]["height"],
                        config["input"]["width"],
                        device=workers.device,
                    )
                )
        except ValueError as error:
            sys.exit(f"train_lasernet.py: --quantization-aware {args.quantization_aware}: {error}")
    trained = workers.wrap(network)
    start, first_step = time.time(), step
    deadline = start + 60 * args.minutes
    max_steps = args.steps if args.steps is not None else math.inf
    if args.stop_at_step is not None:
        max_steps = min(max_steps, args.stop_at_step)

    def out_of_budget():
        return workers.agree_to_stop(time.time() > deadline or step >= max_steps)

    def autocast():
        if args.autocast == "none":
            return contextlib.nullcontext()
        return torch.autocast(workers.device.type, dtype=torch.bfloat16)

    log = open(os.path.join(args.out, "log.txt"), "a") if workers.main else None
    while not out_of_budget():
        trained.train()
        # The same shuffle on every process (seeded by the epoch), so the global batches agree.
        # Seed 0 keeps the order of the runs before --seed existed.
        order = np.random.default_rng(epoch + 1_000_003 * args.seed).permutation(len(samples))
        totals, seen = np.zeros(3), 0
        for i in range(0, len(order) - global_batch + 1, global_batch):
            rate_now = args.lr
            if args.schedule == "cosine":
                rate_now = 0.5 * args.lr * (1 + math.cos(math.pi * min(step, args.steps) / args.steps))
            if step < args.warmup:
                rate_now *= (step + 1) / args.warmup
            for group in optimizer.param_groups:
                group["lr"] = rate_now
            optimizer.zero_grad()
            for a in range(args.accumulate):
                first = i + (workers.rank * args.accumulate + a) * args.batch
                batch = to_batch([samples[j] for j in order[first : first + args.batch]], workers.device)
                # Gradients are averaged across processes once, after the last micro-batch.
                synchronise = a == args.accumulate - 1 or workers.world == 1
                with contextlib.nullcontext() if synchronise else trained.no_sync():
                    image = (
                        batch["image"].contiguous(memory_format=torch.channels_last)
                        if args.channels_last
                        else batch["image"]
                    )
                    with autocast():
                        out = trained(image)
                    # The losses in fp32 whatever the network computed in; the head's output keeps
                    # its strides (forcing it contiguous costs a fifth of the step: the losses read
                    # it channel-last).
                    out = out.float()
                    focal, box, mixture = losses(
                        out,
                        batch,
                        config,
                        args.box_loss,
                        args.label_scale,
                        class_weights,
                        args.box_average,
                        corner_symmetry,
                    )
                    loss = focal * args.focal_weight + box * args.box_weight + mixture
                    (loss / args.accumulate).backward()
                totals += [float(focal), float(box), float(mixture)]
                seen += 1
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            optimizer.step()
            step += 1
            rate = (step - first_step) * global_batch / max(1e-9, time.time() - start)
            if workers.main:
                sys.stdout.write(
                    f"\repoch {epoch + 1} [{i + global_batch}/{len(order)}] focal {totals[0] / seen:.4f} "
                    f"box {totals[1] / seen:.3f} mix {totals[2] / seen:.3f}  {rate:.2f} samples/s   "
                )
                sys.stdout.flush()
            if out_of_budget():
                break
        epoch += 1
        if workers.main:
            print()
            log.write(
                f"epoch {epoch} step {step} focal {totals[0] / max(seen, 1):.5f} box {totals[1] / max(seen, 1):.4f} "
                f"mix {totals[2] / max(seen, 1):.4f} elapsed {time.time() - start:.0f}s\n"
            )
            log.flush()
            torch.save(
                {
                    "state_dict": model.state_dict(),
                    "optimizer": optimizer.state_dict(),
                    "epoch": epoch,
                    "step": step,
                    "config": json.dumps(config),
                },
                checkpoint_path,
            )
            if args.keep_epochs:
                save_model(model, config, os.path.join(args.out, f"model-step{step:06d}.pt"))
    if workers.main:
        save_model(model, config, os.path.join(args.out, "model.pt"))
        print(
            f"saved {os.path.join(args.out, 'model.pt')} after {epoch} epochs, {step} steps "
            f"({workers.world} process(es), {global_batch} samples per step)"
        )
    workers.close()


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("prepare")
    p.add_argument("--bin", required=True)
    p.add_argument("--data", required=True)
    p.add_argument("--config", required=True)
    p.add_argument("--seeds", required=True)
    p.add_argument("--sweeps", type=int, default=30)
    for name in ("vehicles", "bikes", "pedestrians"):
        p.add_argument(f"--{name}", type=int, help=f"{name} per scene (lasernet-sim's default when left out)")
    p.set_defaults(run=command_prepare)
    p = sub.add_parser("train")
    p.add_argument("--data", required=True)
    p.add_argument("--config", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--box-loss", choices=["nll", "kl", "kl-heuristic"], default="kl-heuristic")
    p.add_argument("--label-scale", type=float, default=0.1)
    p.add_argument(
        "--uncertainty-file",
        default="label_uncertainty.json",
        help="per-sequence file of heuristic label scales (lasernet-label-uncertainty --out)",
    )
    p.add_argument("--minutes", type=float, default=30)
    p.add_argument("--steps", type=int, help="total optimizer steps of the run, counting those before --resume")
    p.add_argument(
        "--stop-at-step",
        type=int,
        help="end this sitting once the run has taken this many steps in all (the schedule still plans --steps)",
    )
    p.add_argument("--batch", type=int, default=2, help="samples per micro-batch")
    p.add_argument(
        "--accumulate", type=int, default=1, help="micro-batches whose gradients each process sums before a step"
    )
    p.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    p.add_argument(
        "--autocast",
        choices=["none", "bf16"],
        default="none",
        help="run the network's forward pass under torch.autocast in bfloat16 (oneDNN's bf16 kernels on CPUs)",
    )
    p.add_argument("--channels-last", action="store_true", help="keep the network's activations channels-last (NHWC)")
    p.add_argument(
        "--upsampling",
        choices=["phase", "transposed"],
        default="phase",
        help="the up-sampling's transposed convolutions as one ordinary convolution per output phase "
        "(the same sums, 2x faster training here) or as nn.ConvTranspose2d",
    )
    p.add_argument("--lr", type=float, default=2e-3)
    p.add_argument(
        "--schedule",
        choices=["constant", "cosine"],
        default="constant",
        help="learning rate: constant, or cosine decay from --lr to 0 over --steps",
    )
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--focal-weight", type=float, default=10.0)
    p.add_argument("--box-weight", type=float, default=0.1)
    p.add_argument("--class-weights", help="focal-loss weight per true class, background first, e.g. 1,2,8,8")
    p.add_argument(
        "--box-average",
        choices=["pixels", "classes"],
        default="pixels",
        help="box and mixture losses: mean over all labelled pixels, or mean of per-class means",
    )
    p.add_argument(
        "--corner-symmetry",
        default="none",
        help="which listings of a label's corners the box loss accepts (see CORNER_SHIFTS): "
        "one of " + ", ".join(sorted(CORNER_SHIFTS)) + " for every class, or "
        "CLASS=KIND,... for each, e.g. vehicle=quarter-turn,bike=half-turn,pedestrian=quarter-turn",
    )
    p.add_argument(
        "--quantization-aware",
        metavar="M-int8.lnw",
        help="fine-tune the network of M-int8.lnw (a lasernet-quantize output) as the engine's int8 "
        "plan computes it with that file's activation scales (quantization_aware.py): rounding "
        "in float32, batch norm frozen",
    )
    p.add_argument(
        "--init-weights",
        metavar="M.lnw",
        help="start from the network of a converted model (lasernet-convert's output, batch norm "
        "statistics included) with a fresh optimizer, e.g. to go on training a shipped model "
        "whose checkpoint is gone; its configuration must be --config's but for 'postprocess'",
    )
    p.add_argument(
        "--warmup",
        type=int,
        default=0,
        help="ramp the learning rate linearly from 0 over the run's first N steps: a fresh Adam's "
        "first updates are about --lr per weight whatever the gradient, which throws a "
        "trained network off (--init-weights)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="the training seed: initial weights and the order of the samples (repeats of one recipe)",
    )
    p.add_argument("--resume", action="store_true")
    p.add_argument(
        "--keep-epochs",
        action="store_true",
        help="also write RUN_DIR/model-stepNNNNNN.pt after every epoch (a learning curve's points)",
    )
    p.set_defaults(run=command_train)
    args = parser.parse_args()
    args.run(args)


if __name__ == "__main__":
    main()
