"""The lasernet Python module against the command-line tools it must agree with.

Run by ctest (python.module) with PYTHONPATH at the build tree's python/ folder, --bin at its
tools/ folder and --work a scratch folder (tests/conftest.py).
"""

import json
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import lasernet
from lasernet_testing import ROOT
from lasernet_testing import tool as tool_in

MODEL = os.path.join(ROOT, "models", "lasernet-small.lnw")
SAMPLE = os.path.join(ROOT, "models", "sample", "000000.bin")


@pytest.fixture(scope="session")
def tool(bin_dir):
    return lambda name: tool_in(bin_dir, name)


def detect_json(tool, sweep, threads=1, model=MODEL):
    out = subprocess.run(
        [tool("lasernet-detect"), "--model", model, "--input", sweep, "--threads", str(threads)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return json.loads(out)


def simulated(tool, work, name, sweeps, seed):
    """WORK/NAME, a simulator sequence of `sweeps` sweeps (made once)."""
    sequence = os.path.join(work, name)
    if not os.path.exists(os.path.join(sequence, "sweeps")):
        subprocess.run(
            [tool("lasernet-sim"), "--out", sequence, "--sweeps", str(sweeps), "--seed", str(seed)],
            check=True,
            capture_output=True,
        )
    return sequence


@pytest.fixture(scope="module")
def sim_sweeps(tool, work):
    sequence = simulated(tool, work, "sim", 2, 4242)
    return sorted(os.path.join(sequence, "sweeps", f) for f in os.listdir(os.path.join(sequence, "sweeps")))


@pytest.fixture(scope="module")
def tiny_model(tool, work):
    """A model small enough to call thousands of times: the reference LaserNet at 8 x 32 pixels and
    width 4, random weights, converted by lasernet-convert."""
    path = os.path.join(work, "tiny.lnw")
    if os.path.exists(path):
        return path
    with open(os.path.join(ROOT, "models", "lasernet-64x512.json"), encoding="utf-8") as f:
        config = json.load(f)
    config["input"].update(height=8, width=32)
    for name in config["modules"]:
        config["modules"][name] = {"width": 4, "blocks": 1}
    config_path = os.path.join(work, "tiny.json")
    with open(config_path, "w", encoding="utf-8") as f:
        json.dump(config, f)
    checkpoint = os.path.join(work, "tiny.pt")
    subprocess.run(
        [
            sys.executable,
            os.path.join(ROOT, "tools", "reference", "lasernet_reference.py"),
            "checkpoint",
            "--config",
            config_path,
            "--out",
            checkpoint,
        ],
        check=True,
        capture_output=True,
    )
    subprocess.run(
        [tool("lasernet-convert"), "--checkpoint", checkpoint, "--config", config_path, "--output", path],
        check=True,
        capture_output=True,
    )
    return path


def assert_same_as_json(found, expected):
    """Every field of every detection equal to lasernet-detect's JSON within float32 rounding (the
    JSON prints each float exactly, so 1e-6 relative is already generous)."""
    rows = expected["detections"]
    assert len(found) == len(rows)
    for i, row in enumerate(rows):
        d = found[i]
        assert d["class"] == row["class"]
        assert d["pixels"] == row["pixels"]
        assert d["track"] == row["track"]
        for key in ("score", "heading", "length", "width", "direction_probability"):
            assert d[key] == pytest.approx(row[key], rel=1e-6, abs=1e-6), key
        for key in ("center", "corners", "corner_scales", "covariance", "pose_covariance"):
            np.testing.assert_allclose(
                np.asarray(d[key]).reshape(-1),
                np.asarray(row[key], dtype=np.float64).reshape(-1),
                rtol=1e-6,
                atol=1e-6,
                err_msg=key,
            )
    for key, value in expected["points"].items():
        if key in found.points:
            assert found.points[key] == value, key


def test_detections_equal_lasernet_detect_on_the_sample_and_simulator_sweeps(sim_sweeps, tool):
    detector = lasernet.Detector(MODEL, threads=1)
    for sweep in [SAMPLE] + sim_sweeps:
        found = detector.detect(lasernet.read_kitti_bin(sweep))
        assert len(found) > 0
        assert_same_as_json(found, detect_json(tool, sweep))
        assert found.class_names == [d["class"] for d in found.to_dicts()]
        assert found.corners.shape == (len(found), 4, 2) and found.corners.dtype == np.float32
        assert found.pose_covariances.shape == (len(found), 6, 6)


def test_detect_with_poses_orients_as_lasernet_detect_does(tool, work):
    """detect(pose=, time=) follows the sweeps causally; lasernet-detect --poses runs the same pass
    and then gives a track's earlier sweeps its later direction. So wherever the module's pass had
    decided (probability above 0.5) the two agree to float rounding, and lasernet-detect is decided
    at least there; the first sweep, with no motion seen yet, is undecided in the module."""
    sequence = simulated(tool, work, "moving", 8, 4243)
    out = os.path.join(work, "moving-detections")
    subprocess.run(
        [tool("lasernet-detect"), "--model", MODEL, "--input", os.path.join(sequence, "sweeps"), "--output", out,
         "--poses", os.path.join(sequence, "poses.txt")],
        check=True,
        capture_output=True,
    )  # fmt: skip
    detector = lasernet.Detector(MODEL, threads=1)
    poses = np.loadtxt(os.path.join(sequence, "poses.txt"), ndmin=2)
    decided = 0
    for index, x, y, yaw in poses:
        stem = f"{int(index):06d}"
        found = detector.detect(
            lasernet.read_kitti_bin(os.path.join(sequence, "sweeps", stem + ".bin")), pose=(x, y, yaw), time=0.1 * index
        )
        with open(os.path.join(out, stem + ".json"), encoding="utf-8") as f:
            rows = json.load(f)["detections"]
        assert len(found) == len(rows)
        assert (found.tracks >= 0).all()
        if index == 0:
            assert (found.direction_probabilities == 0.5).all()
        for d, row in zip(found.to_dicts(), rows):
            assert d["track"] == row["track"]
            if d["direction_probability"] > 0.5:
                decided += 1
                assert row["direction_probability"] == pytest.approx(d["direction_probability"], rel=1e-6)
                assert row["heading"] == pytest.approx(d["heading"], abs=1e-6)
            else:
                assert row["direction_probability"] >= 0.5
    assert decided > 0
    detector.reset_motion()
    again = detector.detect(
        lasernet.read_kitti_bin(os.path.join(sequence, "sweeps", "000007.bin")), pose=(0, 0, 0), time=0.0
    )
    assert (again.direction_probabilities == 0.5).all()
    with pytest.raises(ValueError, match="pose and time go together"):
        detector.detect(lasernet.read_kitti_bin(SAMPLE), pose=(0, 0, 0))
    with pytest.raises(ValueError, match=r"pose is \(x, y, yaw\), found 2 values"):
        detector.detect(lasernet.read_kitti_bin(SAMPLE), pose=(0, 0), time=1.0)


def test_kitti_lines_equal_lasernet_detect(sim_sweeps, tool):
    found = lasernet.Detector(MODEL, threads=1).detect(lasernet.read_kitti_bin(sim_sweeps[0]))
    expected = subprocess.run(
        [tool("lasernet-detect"), "--model", MODEL, "--input", sim_sweeps[0], "--format", "kitti"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.splitlines()
    assert found.to_kitti() == expected


def test_a_contiguous_float32_sweep_is_read_where_it_lies():
    points = lasernet.read_kitti_bin(SAMPLE)
    detector = lasernet.Detector(MODEL, threads=1)
    detector.detect(points)
    assert detector.last_input_address == points.ctypes.data
    structured = np.zeros(len(points), dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("intensity", "f4")])
    for i, name in enumerate("xyz"):
        structured[name] = points[:, i]
    structured["intensity"] = points[:, 3]
    detector.detect(structured)
    assert detector.last_input_address != structured.ctypes.data  # converted, as it must be


def test_structured_arrays_with_driver_field_types_give_the_same_detections():
    points = lasernet.read_kitti_bin(SAMPLE)
    # Intensities a uint16 driver would publish, and the same as floats in [0, 1].
    counts = np.round(points[:, 3] * 65535).astype(np.uint16)
    plain = points.copy()
    plain[:, 3] = (counts.astype(np.float64) / 65535).astype(np.float32)
    cloud = np.zeros(len(points), dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"), ("ring", "u2"), ("intensity", "u2")])
    for i, name in enumerate("xyz"):
        cloud[name] = points[:, i]
    cloud["intensity"] = counts
    detector = lasernet.Detector(MODEL, threads=1)
    a, b = detector.detect(plain), detector.detect(cloud)
    assert len(a) == len(b) > 0
    np.testing.assert_array_equal(a.corners, b.corners)
    np.testing.assert_array_equal(a.corner_scales, b.corner_scales)


def test_two_threads_with_two_detectors_run_in_parallel_and_agree_with_serial_runs():
    points = lasernet.read_kitti_bin(SAMPLE)
    detectors = [lasernet.Detector(MODEL, threads=1) for _ in range(2)]
    calls = 12
    serial_results = []
    start = time.perf_counter()
    for d in detectors:
        serial_results.append([d.detect(points).corners for _ in range(calls)])
    serial = time.perf_counter() - start
    parallel_results = [None, None]

    def work(k):
        parallel_results[k] = [detectors[k].detect(points).corners for _ in range(calls)]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    start = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    parallel = time.perf_counter() - start
    for k in range(2):
        for a, b in zip(serial_results[k], parallel_results[k]):
            np.testing.assert_array_equal(a, b)
    # Two cores: with the GIL released the two run side by side in about half the serial time;
    # holding it would make them at least as slow as serial.
    assert parallel < 0.8 * serial, (parallel, serial)


def test_ten_thousand_calls_keep_resident_memory_flat(tiny_model):
    detector = lasernet.Detector(tiny_model, threads=1)
    points = lasernet.read_kitti_bin(SAMPLE)[::50].copy()

    def resident_kib():
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024

    for _ in range(500):
        detector.detect(points)
    before = resident_kib()
    for _ in range(10000):
        detector.detect(points)
    grown = resident_kib() - before
    # Each call makes its Detections arrays and frees them; a leak of even 100 bytes a call would
    # grow by 1 MiB.
    assert grown < 1024, f"resident memory grew by {grown} KiB over 10,000 calls"


def test_every_bad_input_raises_a_named_exception(tiny_model, work):
    detector = lasernet.Detector(tiny_model, threads=1, max_points=100)
    good = lasernet.read_kitti_bin(SAMPLE)[:50].copy()
    with pytest.raises(ValueError, match="expected float32, got int32"):
        detector.detect(good.astype(np.int32))
    with pytest.raises(ValueError, match=r"expected an \(N, 4\) array .* got shape \(50, 3\)"):
        detector.detect(good[:, :3].copy())
    with pytest.raises(ValueError, match="not C-contiguous"):
        detector.detect(np.asfortranarray(good))
    poisoned = good.copy()
    poisoned[3, 1] = np.nan
    with pytest.raises(ValueError, match="row 3 is not finite"):
        detector.detect(poisoned)
    assert len(detector.detect(poisoned, drop_nonfinite=True).points) > 0
    with pytest.raises(ValueError, match="more than this detector's max_points of 100"):
        detector.detect(lasernet.read_kitti_bin(SAMPLE)[:101].copy())
    with pytest.raises(ValueError, match="no field 'z'"):
        detector.detect(np.zeros(4, dtype=[("x", "f4"), ("y", "f4")]))
    with pytest.raises(ValueError, match="field 'x' is int32"):
        detector.detect(np.zeros(4, dtype=[("x", "i4"), ("y", "f4"), ("z", "f4")]))
    with pytest.raises(ValueError, match="precision"):
        lasernet.Detector(tiny_model, precision="fp16")
    with pytest.raises(ValueError, match="threads must be 1 to 256"):
        lasernet.Detector(tiny_model, threads=0)
    missing = os.path.join(work, "no-such-model.lnw")
    with pytest.raises((ValueError, RuntimeError), match="no-such-model.lnw"):
        lasernet.Detector(missing)
    with pytest.raises(ValueError, match="image: expected a C-contiguous float32 array of shape"):
        lasernet.Network(tiny_model, threads=1).run(np.zeros((5, 4, 4), np.float32))


def test_readers_range_image_and_network_agree_with_the_tools(tiny_model, tool, work):
    points = lasernet.read_kitti_bin(SAMPLE)
    np.testing.assert_array_equal(points, np.fromfile(SAMPLE, np.float32).reshape(-1, 4))
    pcd = os.path.join(work, "three.pcd")
    with open(pcd, "w", encoding="utf-8") as f:
        f.write(
            "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 3\nHEIGHT 1\n"
            "POINTS 3\nDATA ascii\n1 2 3 40\n4 5 6 80\n7 8 9 120\n"
        )
    np.testing.assert_allclose(
        lasernet.read_pcd(pcd, intensity_scale=255.0),
        [[1, 2, 3, 40 / 255], [4, 5, 6, 80 / 255], [7, 8, 9, 120 / 255]],
        rtol=1e-6,
    )
    projection = lasernet.RangeImage(tiny_model)
    assert projection.shape == (8, 32)
    image, cells = projection.project(points)
    assert image.shape == (5, 8, 32) and cells.shape == (8, 32)
    assert (cells >= 0).sum() == int(image[4].sum())  # occupancy is 1 exactly where a point is
    head = lasernet.Network(tiny_model, threads=1).run(image)
    # lasernet-infer on the same image: the same engine, so the same floats.
    np.save(os.path.join(work, "image.npy"), image)
    subprocess.run(
        [
            tool("lasernet-infer"),
            "--model",
            tiny_model,
            "--input",
            os.path.join(work, "image.npy"),
            "--output",
            os.path.join(work, "head.npy"),
        ],
        check=True,
        capture_output=True,
    )
    np.testing.assert_array_equal(head, np.load(os.path.join(work, "head.npy")))
    assert lasernet.__version__.count(".") == 2


def test_running_out_of_memory_is_a_memory_error_naming_the_file_and_the_bytes(tmp_path):
    # 5 million points (80 MB): under an address-space limit just above what reading a small sweep
    # needs, reading this one must fail in the library's reader, which names the file and the bytes.
    huge = tmp_path / "huge.bin"
    np.zeros((5_000_000, 4), np.float32).tofile(huge)
    small = tmp_path / "small.bin"
    np.zeros((1000, 4), np.float32).tofile(small)
    child = (
        "import resource, sys\n"
        "limit = int(sys.argv[1]) << 20\n"
        "resource.setrlimit(resource.RLIMIT_AS, (limit, limit))\n"
        "import lasernet\n"
        "try:\n"
        "    lasernet.read_kitti_bin(sys.argv[2])\n"
        "except MemoryError as e:\n"
        "    print('MemoryError:', e)\n"
        "    sys.exit(3)\n"
    )
    for mib in range(128, 8192, 32):
        if subprocess.run([sys.executable, "-c", child, str(mib), str(small)], capture_output=True).returncode == 0:
            break
    else:
        pytest.fail("reading a 1000-point sweep failed under every limit up to 8 GiB")
    result = subprocess.run([sys.executable, "-c", child, str(mib), str(huge)], capture_output=True, text=True)
    assert result.returncode == 3, result.stdout + result.stderr
    assert f"{huge}: out of memory: cannot allocate " in result.stdout and " bytes (" in result.stdout, result.stdout
