"""What the Python tests share: the repository's paths, a build's tools, a scratch folder per test,
and checks that report every failure of a test before it fails, so that one run shows all that
broke. pytest runs the tests (pyproject.toml puts tools/reference and tests/support on its path;
tests/conftest.py adds the options and fixtures), and CMake registers each file with ctest."""

import os
import shutil

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MODELS = os.path.join(ROOT, "models")
REFERENCE = os.path.join(ROOT, "tools", "reference")
SHIPPED_MODEL = os.path.join(MODELS, "lasernet-small.lnw")
SHIPPED_CONFIG = os.path.join(MODELS, "lasernet-small-64x512.json")
SAMPLE_SWEEP = os.path.join(MODELS, "sample", "000000.bin")


def tool(bin_dir, name):
    """The path of a command-line tool in a build's tools folder: lasernet-label-uncertainty is
    BIN/label_uncertainty/lasernet-label-uncertainty."""
    return os.path.join(bin_dir, name[len("lasernet-") :].replace("-", "_"), name)


def fresh_folder(path):
    shutil.rmtree(path, ignore_errors=True)
    os.makedirs(path)
    return path


class Checks:
    """checks(name, condition, detail) prints ok or FAIL (with the detail) and remembers a failure;
    checks.verify() at the end fails the test naming every failed check."""

    def __init__(self):
        self.failures = []

    def __call__(self, name, condition, detail=""):
        print(f"{'ok  ' if condition else 'FAIL'}  {name}{'' if condition else ' ' + str(detail)}", flush=True)
        if not condition:
            self.failures.append(name)
        return condition

    def verify(self):
        assert not self.failures, f"{len(self.failures)} check(s) failed: " + "; ".join(self.failures)
