#!/usr/bin/python3
"""A pipeline model of the AArch64 micro-kernels, since no ARM core is here to time them (issue 21).

For each micro-kernel this compiles its source for AArch64 exactly as the cross build does (the
command ninja has for its object, with -S), takes from the assembly the main tile's inner loop (the
innermost loop with the most of the tile's multiply-accumulate: FMLA, SDOT, BFMMLA, USMMLA), and
runs llvm-mca-16 -mcpu=neoverse-n2 over it. The fraction reported is the multiply-accumulates per
cycle the model sustains over the ones Neoverse N2 can issue (its two 128-bit FP/ASIMD pipes, V0
and V1, each take one a cycle), and beside it the scalar multiply-adds per cycle that makes: a
matrix multiply (BFMMLA, USMMLA) does twice a dot product's (BFDOT, SDOT) at the same issue rate.

For Cortex-A78 and Neoverse V1, whose LLVM 16 models are older cores' stand-ins, it counts instead
against the pipes and latencies of Arm's Software Optimization Guides (tabled in PIPES below): a
loop keeps every pipe busy when its independent accumulators are at least pipes x latency and its
loads, at the rate the pipes would consume multiply-accumulates, fit the load pipes.

usage: aarch64_pipeline_model.py [--build build-aarch64] [--markdown docs/performance.md] [--check 0.90]
  --markdown replaces the text between the markers "<!-- aarch64-pipeline-model -->" and
  "<!-- /aarch64-pipeline-model -->" in that file with the table.
  --check F exits 1 when a loop sustains less than F of N2's issue rate or a count fails (the
  cross build's ctest aarch64.pipeline_model, so that a change of code or compiler that spills
  the tiles again fails CI).
"""

import argparse
import os
import re
import shlex
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# (name, the object ninja builds, the tile function, accumulators the tile keeps live, its
# multiply-accumulate: the inner loop is the one with most of these, not the epilogue's FMLAs)
KERNELS = [
    (
        "fp32 brgemm_f32_5x16_neon, 5 px x 16 ch",
        "kernels/CMakeFiles/lasernet_gemm_neon.dir/src/brgemm/brgemm_f32_xsimd.cpp.o",
        "tile<5, 4, (lasernet::kernels::detail::neon::(anonymous namespace)::Residual)2>(",
        20,
        "fmla",
    ),
    (
        "fp32 NCHW GEMM (neon), 8 x 8",
        "kernels/CMakeFiles/lasernet_gemm_neon.dir/src/gemm/gemm_xsimd.cpp.o",
        "micro_kernel<8,",
        16,
        "fmla",
    ),
    (
        "bf16 brgemm_bf16_4x24_neon_bf16, 4 px x 24 ch",
        "kernels/CMakeFiles/lasernet_brgemm_neon_bf16.dir/src/brgemm/brgemm_bf16_4x24_neon_bf16.cpp.o",
        "tile<lasernet::kernels::detail::neon_bf16::(anonymous namespace)::Bf16Ops, 4, 6, "
        "(lasernet::kernels::detail::neon_bf16::(anonymous namespace)::Output)0>(",
        24,
        "bfmmla",
    ),
    (
        "int8 brgemm_u8s8_4x16_neon_dotprod, 4 px x 16 ch",
        "kernels/CMakeFiles/lasernet_brgemm_neon_dotprod.dir/src/brgemm/brgemm_u8s8_4x16_neon_dotprod.cpp.o",
        "tile<4, 4, (lasernet::kernels::detail::brgemm::Int8Output)0>(",
        16,
        "sdot",
    ),
    (
        "int8 brgemm_u8s8_4x24_neon_i8mm, 4 px x 24 ch",
        "kernels/CMakeFiles/lasernet_brgemm_neon_i8mm.dir/src/brgemm/brgemm_u8s8_4x24_neon_i8mm.cpp.o",
        "tile<lasernet::kernels::detail::neon_i8mm::(anonymous namespace)::Int8Ops, 4, 6, "
        "(lasernet::kernels::detail::brgemm::Int8Output)0>(",
        24,
        "usmmla",
    ),
]

MULTIPLY_ACCUMULATE = re.compile(r"^\s*(fmla|bfdot|sdot|udot|bfmmla|smmla|usmmla)\s")
LOAD = re.compile(r"^\s*(ld1r|ld1|ldr|ldp|ldur)\s+[{qdsv]")

N2_PIPES = 2
# Scalar multiply-adds of one instruction on 128-bit registers: an MMLA does twice a dot product's.
WORK = {"fmla": 4, "bfdot": 8, "sdot": 16, "udot": 16, "bfmmla": 16, "smmla": 32, "usmmla": 32}
# Arm Cortex-A78 and Neoverse V1 Software Optimization Guides: 128-bit FP/ASIMD pipes, the
# latency of a dependent multiply-accumulate (FMLA; BFDOT; SDOT), and the load pipes. The
# latencies are the guides' upper figures, so a tile that covers them covers the others. For the
# matrix multiplies (BFMMLA, USMMLA) the latencies are LLVM 16's Neoverse N2 model's, 5 and 3, and
# the count assumes that every pipe takes them: the most a tile must cover.
# None: the core lacks the instruction (Cortex-A78 has neither FEAT_BF16 nor FEAT_I8MM).
PIPES = {
    "Cortex-A78": {
        "pipes": 2,
        "latency": {"fmla": 4, "bfdot": None, "sdot": 3, "bfmmla": None, "usmmla": None},
        "loads": 2,
    },
    "Neoverse V1": {"pipes": 4, "latency": {"fmla": 4, "bfdot": 4, "sdot": 3, "bfmmla": 5, "usmmla": 3}, "loads": 3},
}


def compile_to_assembly(build, obj, out):
    commands = (
        subprocess.run(["ninja", "-C", build, "-t", "commands", obj], check=True, capture_output=True, text=True)
        .stdout.strip()
        .splitlines()
    )
    args = shlex.split(commands[-1])
    # Everything but the dependency file and the object: the same compiler, flags and source.
    with_value = {"-MT", "-MF", "-o"}
    kept, skip = [], False
    for a in args:
        if skip:
            skip = False
        elif a in with_value:
            skip = True
        elif a not in ("-MD", "-c"):
            kept.append(a)
    subprocess.run(kept + ["-S", "-o", out], check=True, cwd=build)


def demangled_functions(path):
    text = open(path).read().splitlines()
    labels = [(i, line[:-1]) for i, line in enumerate(text) if re.match(r"^[_A-Za-z][\w.$]*:$", line)]
    names = subprocess.run(
        ["c++filt"], input="\n".join(name for _, name in labels), capture_output=True, text=True, check=True
    ).stdout.splitlines()
    return text, [(i, raw, pretty) for (i, raw), pretty in zip(labels, names)]


def function_body(text, functions, wanted):
    for n, (start, raw, pretty) in enumerate(functions):
        if wanted in pretty and not raw.startswith(".L"):
            end = len(text)
            for later_start, later_raw, _ in functions[n + 1 :]:
                if not later_raw.startswith(".L"):
                    end = later_start
                    break
            return text[start:end], pretty
    raise SystemExit(f"no function matching {wanted!r}")


# b, bne or b.ne, cbz, tbnz, ...: any branch whose last operand is a local label.
BRANCH = re.compile(
    r"^\s*(b|b\.?(?:eq|ne|cs|hs|cc|lo|mi|pl|vs|vc|hi|ls|ge|lt|gt|le)|cbnz|cbz|tbnz|tbz)\s.*?(\.L\w+)\s*$"
)


def hottest_loop(body, op):
    """The instructions of the innermost loop with the most `op`s: from a label to the
    last branch back to it, holding no other such loop. GCC rotates loops, so the region may span
    several basic blocks; llvm-mca runs it as straight-line code, the path of an iteration that
    takes no early exit."""
    instructions, labels = [], {}
    for line in body:
        m = re.match(r"^(\.L\w+):", line)
        if m:
            labels[m.group(1)] = len(instructions)
        elif line.strip() and not line.strip().startswith("."):
            instructions.append(line)
    loops = []
    for end, line in enumerate(instructions):
        m = BRANCH.match(line)
        if m and m.group(2) in labels and labels[m.group(2)] <= end:
            loops.append((labels[m.group(2)], end))
    innermost = [(a, b) for a, b in loops if not any((a, b) != (c, d) and a <= c and d <= b for c, d in loops)]
    best = None
    for a, b in innermost:
        block = instructions[a : b + 1]
        count = sum(1 for line in block if re.match(rf"^\s*{op}\s", line))
        if best is None or count > best[0]:
            best = (count, block)
    if best is None or best[0] == 0:
        raise SystemExit("no loop with multiply-accumulates")
    return best[1]


def mca(block, cpu):
    with tempfile.NamedTemporaryFile("w", suffix=".s", delete=False) as f:
        f.write("\n".join(block) + "\n")
        path = f.name
    out = subprocess.run(
        ["llvm-mca-16", f"-mcpu={cpu}", "-mtriple=aarch64-linux-gnu", "-iterations=400", path],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    os.unlink(path)
    iterations = int(re.search(r"Iterations:\s+(\d+)", out).group(1))
    cycles = int(re.search(r"Total Cycles:\s+(\d+)", out).group(1))
    return cycles / iterations


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--build", default=os.path.join(ROOT, "build-aarch64"))
    parser.add_argument("--markdown")
    parser.add_argument("--check", type=float)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as work:
        for name, obj, wanted, accumulators, op in KERNELS:
            assembly = os.path.join(work, os.path.basename(obj) + ".s")
            compile_to_assembly(args.build, obj, assembly)
            text, functions = demangled_functions(assembly)
            body, _ = function_body(text, functions, wanted)
            block = hottest_loop(body, op)
            macs = sum(1 for line in block if MULTIPLY_ACCUMULATE.match(line))
            loads = sum(1 for line in block if LOAD.match(line))
            cycles = mca(block, "neoverse-n2")
            fraction = macs / N2_PIPES / cycles
            counts = []
            for core, p in PIPES.items():
                latency = p["latency"][{"udot": "sdot", "smmla": "usmmla"}.get(op, op)]
                if latency is None:
                    counts.append(f"{core}: no {op}")
                    continue
                needed = p["pipes"] * latency
                load_rate = loads / (macs / p["pipes"])
                ok = accumulators >= needed and load_rate <= p["loads"]
                counts.append(
                    f"{core}: {accumulators} >= {needed} chains, "
                    f"{load_rate:.2f} <= {p['loads']} load instructions/cycle"
                    f" {'yes' if ok else 'NO'}"
                )
            rows.append((name, op, len(block), macs, loads, cycles, fraction, counts))
    lines = [
        "| micro-kernel | inner loop | Neoverse N2 (llvm-mca-16): cycles / iteration | of N2's "
        "multiply-accumulate issue | scalar multiply-adds / cycle on N2 | "
        "Cortex-A78 and Neoverse V1: pipes filled (count) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name, op, instructions, macs, loads, cycles, fraction, counts in rows:
        lines.append(
            f"| {name} | {instructions} instructions: {macs} {op}, {loads} loads (ldp counts once) | {cycles:.2f} "
            f"(ideal {macs / N2_PIPES:.1f}) | {100 * fraction:.1f}% | {macs * WORK[op] / cycles:.1f} "
            f"(of {N2_PIPES * WORK[op]}) | {'; '.join(counts)} |"
        )
    table = "\n".join(lines)
    print(table)
    if args.markdown:
        doc = open(args.markdown).read()
        begin, end = "<!-- aarch64-pipeline-model -->", "<!-- /aarch64-pipeline-model -->"
        if begin not in doc or end not in doc:
            raise SystemExit(f"{args.markdown} has no {begin} ... {end} markers")
        head, rest = doc.split(begin, 1)
        _, tail = rest.split(end, 1)
        open(args.markdown, "w").write(f"{head}{begin}\n{table}\n{end}{tail}")
    if args.check is not None:
        short = [
            name
            for name, *_, fraction, counts in rows
            if fraction < args.check or any(c.endswith(" NO") for c in counts)
        ]
        for name in short:
            print(f"FAIL  {name}: below {100 * args.check:.0f}% of N2's issue rate, or a core's pipes not filled")
        return 1 if short else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
