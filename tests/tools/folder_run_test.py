"""lasernet-detect over a folder as a fleet run uses it, end to end through the CLI: interrupted
runs (SIGTERM, SIGINT, SIGKILL) leave only complete outputs and --resume finishes them with the
results of an uninterrupted run; --shard I/N partitions the folder; --jobs gives the same per-sweep
results; the progress line appears on a terminal and one summary line otherwise; an output folder
that fills up leaves only complete outputs and names the failed sweeps; a sweep too large for the
memory left names its file and the bytes asked for.

usage: /usr/bin/python3 -m pytest tests/tools/folder_run_test.py[::test_folder_full_disk] --bin BUILD/tools
       --work DIR [--sanitized]

test_folder_full_disk needs a small filesystem of its own: it mounts a tmpfs (as root, or as root
of a user namespace with `unshare`); where neither is allowed it is skipped (exit 77), saying why.
"""

import json
import os
import pty
import resource
import select
import shutil
import signal
import subprocess
import time
from types import SimpleNamespace

import pytest

from lasernet_testing import REFERENCE, ROOT, SHIPPED_CONFIG, SHIPPED_MODEL, tool

# A wait longer than this for a run is a hang: the 200-sweep run takes some 10 s natively.
RUN_TIMEOUT = 600


class Checks:
    def __init__(self):
        self.failures, self.passed = [], 0

    def check(self, name, condition, detail=""):
        if condition:
            self.passed += 1
            print(f"ok    {name}", flush=True)
        else:
            self.failures.append(name)
            print(f"FAIL  {name} {detail}", flush=True)
        return condition


def visible_files(folder):
    return sorted(n for n in os.listdir(folder) if not n.startswith("."))


def hidden_files(folder):
    return sorted(n for n in os.listdir(folder) if n.startswith("."))


def read_outputs(folder):
    """Every visible output's bytes, by name."""
    return {n: open(os.path.join(folder, n), "rb").read() for n in visible_files(folder)}


def parses(data):
    try:
        parsed = json.loads(data)
    except ValueError:
        return False
    return isinstance(parsed, dict) and isinstance(parsed.get("detections"), list)


class FolderRun:
    def __init__(self, args, checks):
        self.args, self.checks = args, checks
        self.work = args.work
        self.sweeps = os.path.join(self.work, "sim", "sweeps")
        self.names = None
        self.reference = None
        self.mount_prefix = []

    def detect(self, output, *extra):
        return [self.args.detect, "--model", self.args.model, "--input", self.sweeps, "--output", output, *extra]

    def run(self, output, *extra, **kwargs):
        return subprocess.run(
            self.detect(output, *extra), capture_output=True, text=True, timeout=RUN_TIMEOUT, **kwargs
        )

    def fresh(self, name):
        path = os.path.join(self.work, name)
        shutil.rmtree(path, ignore_errors=True)
        return path

    def setup(self):
        shutil.rmtree(os.path.join(self.work, "sim"), ignore_errors=True)
        subprocess.run(
            [
                self.args.sim,
                "--out",
                os.path.join(self.work, "sim"),
                "--sweeps",
                str(self.args.sweeps),
                "--seed",
                "4700",
            ],
            check=True,
            capture_output=True,
            timeout=RUN_TIMEOUT,
        )
        self.names = sorted(n[:-4] + ".json" for n in os.listdir(self.sweeps) if n.endswith(".bin"))
        out = self.fresh("reference")
        result = self.run(out)
        self.checks.check("an uninterrupted run succeeds", result.returncode == 0, result.stderr)
        self.reference = read_outputs(out)
        self.checks.check(
            f"it writes all {len(self.names)} outputs, each a detection list",
            sorted(self.reference) == self.names and all(map(parses, self.reference.values())),
        )
        lines = result.stderr.splitlines()
        self.checks.check(
            "off a terminal it prints one summary line and no progress line",
            len(lines) == 1
            and "\r" not in result.stderr
            and f"{len(self.names)} of {len(self.names)} sweeps" in lines[0]
            and "0 failed" in lines[0],
            repr(result.stderr),
        )

    def equal_to_reference(self, outputs):
        return all(self.reference.get(n) == data for n, data in outputs.items())

    def interrupted(self, sig, expected_status):
        label = signal.Signals(sig).name
        out = self.fresh(f"interrupted-{label}")
        os.makedirs(out)
        process = subprocess.Popen(self.detect(out), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # Stop it once a fifth of the outputs are there: mid-run, with sweeps still to do.
        deadline = time.monotonic() + RUN_TIMEOUT
        while len(visible_files(out)) < len(self.names) // 5 and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        process.send_signal(sig)
        _, stderr = process.communicate(timeout=RUN_TIMEOUT)
        outputs = read_outputs(out)
        if sig == signal.SIGKILL:
            self.checks.check(f"{label}: killed", process.returncode == -signal.SIGKILL, str(process.returncode))
        else:
            self.checks.check(
                f"{label}: exits {expected_status}, saying so and how to finish",
                process.returncode == expected_status and f"stopped by {label}" in stderr and "--resume" in stderr,
                f"{process.returncode} {stderr!r}",
            )
            self.checks.check(f"{label}: leaves no temporary file", hidden_files(out) == [], str(hidden_files(out)))
        self.checks.check(f"{label}: stopped before the end", 0 < len(outputs) < len(self.names), str(len(outputs)))
        self.checks.check(
            f"{label}: every output left is complete and the uninterrupted run's",
            all(map(parses, outputs.values())) and self.equal_to_reference(outputs),
        )
        result = self.run(out, "--resume")
        self.checks.check(
            f"{label}: --resume finishes",
            result.returncode == 0 and f"{len(outputs)} already complete" in result.stderr,
            result.stderr,
        )
        self.checks.check(
            f"{label}: then the outputs are the uninterrupted run's, byte for byte", read_outputs(out) == self.reference
        )
        self.checks.check(f"{label}: and no temporary file is left", hidden_files(out) == [], str(hidden_files(out)))

    def shards(self):
        for count in range(1, 5):
            seen = {}
            for index in range(count):
                out = self.fresh(f"shard-{index}-of-{count}")
                result = self.run(out, "--shard", f"{index}/{count}")
                if not self.checks.check(f"--shard {index}/{count} succeeds", result.returncode == 0, result.stderr):
                    continue
                for name, data in read_outputs(out).items():
                    seen.setdefault(name, []).append(data)
            self.checks.check(
                f"N = {count}: the shards' outputs partition the folder",
                sorted(seen) == self.names and all(len(v) == 1 for v in seen.values()),
            )
            self.checks.check(
                f"N = {count}: each equal to the single run's",
                all(self.reference.get(n) == v[0] for n, v in seen.items()),
            )
            if count == 4:
                sizes = []
                for index in range(count):
                    sizes.append(len(visible_files(os.path.join(self.work, f"shard-{index}-of-{count}"))))
                # A hash's shares: binomial, so each within 5 standard deviations of an even split.
                n, p = len(self.names), 1 / count
                spread = 5 * (n * p * (1 - p)) ** 0.5
                self.checks.check(
                    "N = 4: the shares are near even", all(abs(s - n * p) <= spread for s in sizes), str(sizes)
                )

    def jobs(self):
        out = self.fresh("jobs")
        result = self.run(out, "--jobs", "2")
        self.checks.check(
            "--jobs 2 succeeds and says so",
            result.returncode == 0 and "2 job(s) x 1 thread(s)" in result.stderr,
            result.stderr,
        )
        self.checks.check("--jobs 2: the outputs are the single detector's", read_outputs(out) == self.reference)

    def progress(self):
        out = self.fresh("progress")
        primary, secondary = pty.openpty()
        process = subprocess.Popen(self.detect(out), stdout=subprocess.DEVNULL, stderr=secondary, close_fds=True)
        os.close(secondary)
        seen = b""
        while True:
            ready, _, _ = select.select([primary], [], [], RUN_TIMEOUT)
            if not ready:
                break
            try:
                chunk = os.read(primary, 4096)
            except OSError:  # EIO: the terminal's other end closed with the process
                break
            if not chunk:
                break
            seen += chunk
        os.close(primary)
        process.wait(timeout=RUN_TIMEOUT)
        text = seen.decode(errors="replace")
        redraws = [part for part in text.split("\r") if "sweeps/s" in part and "left" in part]
        self.checks.check(
            "on a terminal the progress line is redrawn in place with the rate and the time left",
            process.returncode == 0 and len(redraws) >= 1,
            repr(text[-400:]),
        )
        total = len(self.names)
        self.checks.check(
            "its last state counts every sweep, then the summary follows",
            f"{total}/{total} sweeps" in text and f"{total} of {total} sweeps" in text,
            repr(text[-400:]),
        )

    def in_small_filesystem(self, mount_point, size, command):
        """Runs `command` with a tmpfs of `size` mounted at `mount_point`; returns its result and
        every file the tmpfs held afterwards (name: bytes), or None where no mount is allowed."""
        listing = mount_point + ".listing"
        lister = (
            "import json,os,sys\nd=sys.argv[1]\n"
            "print(json.dumps({n: open(os.path.join(d,n),'rb').read().decode('latin-1') for n in os.listdir(d)}))"
        )
        script = (
            f'mount -t tmpfs -o size={size} tmpfs "$0" || exit 99; "$@"; status=$?; '
            f'/usr/bin/python3 -c "$LISTER" "$0" > "$0.listing"; umount "$0"; exit $status'
        )
        os.makedirs(mount_point, exist_ok=True)
        result = subprocess.run(
            self.mount_prefix + ["sh", "-c", script, mount_point, *command],
            capture_output=True,
            text=True,
            timeout=RUN_TIMEOUT,
            env=dict(os.environ, LISTER=lister),
        )
        files = {n: d.encode("latin-1") for n, d in json.loads(open(listing).read()).items()}
        return result, files

    def can_mount(self, mount_point):
        why = []
        os.makedirs(mount_point, exist_ok=True)
        for prefix in ([], ["unshare", "--user", "--map-root-user", "--mount"]):
            if prefix and shutil.which(prefix[0]) is None:
                why.append(f"no {prefix[0]}")
                continue
            probe = subprocess.run(
                prefix + ["sh", "-c", f"mount -t tmpfs -o size=64k tmpfs {mount_point} && " f"umount {mount_point}"],
                capture_output=True,
                text=True,
            )
            if probe.returncode == 0:
                self.mount_prefix = prefix
                return None
            why.append(f"{' '.join(prefix + ['mount'])}: {probe.stderr.strip()}")
        return "; ".join(why)

    def full_disk(self):
        mount_point = self.fresh("full-disk")
        why = self.can_mount(mount_point)
        if why is not None:
            print(f"SKIP  full_disk: cannot mount a tmpfs here ({why})")
            return "skipped"
        # A few outputs fit (each some 70-80 KiB), the rest find the disk full.
        result, files = self.in_small_filesystem(mount_point, "256k", self.detect(mount_point))
        complete = {n: d for n, d in files.items() if not n.startswith(".")}
        failed_names = [n for n in self.names if n not in complete]
        self.checks.check("full disk: exits 1", result.returncode == 1, f"{result.returncode} {result.stderr[-400:]}")
        self.checks.check(
            "full disk: some outputs fitted, the others failed", 0 < len(complete) < len(self.names), str(len(complete))
        )
        self.checks.check(
            "full disk: nothing but complete outputs left (no temporary, no truncated file)",
            sorted(complete) == sorted(files)
            and all(map(parses, complete.values()))
            and self.equal_to_reference(complete),
            str(sorted(files))[:400],
        )
        self.checks.check(
            "full disk: each failed sweep named with the reason",
            all(f"{n}: write failed: No space left on device" in result.stderr for n in failed_names)
            and f"{len(failed_names)} of {len(self.names)} sweeps" in result.stderr,
            result.stderr[-600:],
        )
        # A converted model (some 1 MiB) into 256 KiB: an error naming it, and no partial file.
        converted = os.path.join(mount_point, "model.lnw")
        result, files = self.in_small_filesystem(
            mount_point,
            "256k",
            [
                self.args.convert,
                "--model",
                self.args.model,
                "--config",
                self.args.config,
                "--override-config",
                "--output",
                converted,
            ],
        )
        self.checks.check(
            "full disk: lasernet-convert fails naming its output and leaves no file behind",
            result.returncode == 1
            and f"{converted}: write failed: No space left on device" in result.stderr
            and not files,
            f"{result.returncode} {result.stderr[-300:]} {sorted(files)}",
        )
        return "ran"

    def out_of_memory(self):
        # 5 million points (80 MB), more than the memory limit below leaves after the detector's load.
        big = os.path.join(self.work, "big")
        shutil.rmtree(big, ignore_errors=True)
        os.makedirs(big)
        sweep = os.path.join(big, "huge.bin")
        with open(os.path.join(self.sweeps, sorted(os.listdir(self.sweeps))[0]), "rb") as f:
            one = f.read()
        with open(sweep, "wb") as f:
            copies = 5_000_000 * 16 // len(one) + 1
            for _ in range(copies):
                f.write(one)
        small_sweep = os.path.join(self.sweeps, sorted(os.listdir(self.sweeps))[0])

        def limited(limit):
            def apply():
                resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

            return apply

        # The smallest address-space limit (in 32 MiB steps) under which an ordinary sweep runs: the
        # huge one needs some 160 MB more (its bytes and its points) and must then fail for memory.
        limit = None
        for mib in range(128, 4096, 32):
            probe = subprocess.run(
                [self.args.detect, "--model", self.args.model, "--input", small_sweep],
                capture_output=True,
                text=True,
                preexec_fn=limited(mib << 20),
                timeout=RUN_TIMEOUT,
            )
            if probe.returncode == 0:
                limit = mib << 20
                break
        if not self.checks.check("an ordinary sweep runs under some address-space limit", limit is not None):
            return
        result = subprocess.run(
            [self.args.detect, "--model", self.args.model, "--input", sweep],
            capture_output=True,
            text=True,
            preexec_fn=limited(limit),
            timeout=RUN_TIMEOUT,
        )
        self.checks.check(
            "out of memory: exit 1 naming the sweep, 'out of memory' and the bytes asked for",
            result.returncode == 1
            and f"{sweep}: out of memory: cannot allocate" in result.stderr
            and " bytes (" in result.stderr,
            f"{result.returncode} {result.stderr[-400:]}",
        )
        shutil.rmtree(big)


def folder_run(bin_dir, work, sanitized, cases):
    """The cases on 200 simulated sweeps and the shipped model; built with sanitizers, where the
    shipped model takes some 10 s a sweep, on 20 sweeps and a random 4-channel LaserNet made here,
    without the out-of-memory case (the sanitizers reserve more address space than any limit)."""
    args = SimpleNamespace(
        sim=tool(bin_dir, "lasernet-sim"),
        detect=tool(bin_dir, "lasernet-detect"),
        convert=tool(bin_dir, "lasernet-convert"),
        model=SHIPPED_MODEL,
        config=SHIPPED_CONFIG,
        work=work,
        sweeps=20 if sanitized else 200,
    )
    os.makedirs(args.work, exist_ok=True)
    if sanitized:
        subprocess.run(
            [
                "/usr/bin/python3",
                os.path.join(ROOT, "tests", "support", "small_detector_fixture.py"),
                "--source",
                ROOT,
                "--out",
                args.work,
                "--height",
                "64",
                "--columns",
                "512",
                "--width",
                "4",
                "--points",
                "1000",
            ],
            check=True,
        )
        subprocess.run(
            [
                "/usr/bin/python3",
                os.path.join(REFERENCE, "lasernet_reference.py"),
                "checkpoint",
                "--config",
                os.path.join(args.work, "small.json"),
                "--out",
                os.path.join(args.work, "small.pt"),
            ],
            check=True,
            capture_output=True,
        )
        args.model = os.path.join(args.work, "small.lnw")
        subprocess.run(
            [
                args.convert,
                "--checkpoint",
                os.path.join(args.work, "small.pt"),
                "--config",
                os.path.join(args.work, "small.json"),
                "--output",
                args.model,
            ],
            check=True,
            capture_output=True,
        )
    if sanitized and "memory" in cases:
        cases.remove("memory")
    checks = Checks()
    run = FolderRun(args, checks)
    run.setup()
    skipped = False
    for case in cases:
        if case == "interrupt":
            run.interrupted(signal.SIGTERM, 143)
            run.interrupted(signal.SIGINT, 130)
            run.interrupted(signal.SIGKILL, None)
        elif case == "shard":
            run.shards()
        elif case == "jobs":
            run.jobs()
        elif case == "progress":
            run.progress()
        elif case == "full_disk":
            skipped = run.full_disk() == "skipped"
        elif case == "memory":
            run.out_of_memory()
    print(f"{checks.passed} passed, {len(checks.failures)} failed")
    assert not checks.failures, "failed: " + "; ".join(checks.failures)
    return skipped


def test_folder_run(bin_dir, work, sanitized):
    folder_run(bin_dir, work, sanitized, ["interrupt", "shard", "jobs", "progress", "memory"])


def test_folder_full_disk(bin_dir, work, sanitized):
    skipped = folder_run(bin_dir, work, sanitized, ["full_disk"])
    if skipped:
        pytest.skip("no small filesystem of its own could be mounted here (see the output)")
