"""Builds the lasernet Python module through the project's CMake (tools/python): what pip runs for
`python3 -m pip install --no-build-isolation .`."""

import glob
import os
import re
import shutil
import subprocess
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = os.path.dirname(os.path.abspath(__file__))


def version():
    with open(os.path.join(ROOT, "CMakeLists.txt"), encoding="utf-8") as f:
        return re.search(r"project\(lasernet_cpu VERSION ([0-9.]+)", f.read()).group(1)


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        # LASERNET_BUILD_DIR puts CMake's build where the caller wants it (the test suite: its own
        # scratch folder) instead of setuptools' build/temp.* beside the sources.
        build = os.path.abspath(os.environ.get("LASERNET_BUILD_DIR") or os.path.join(self.build_temp, "cmake"))
        subprocess.run(
            [
                "cmake",
                "-S",
                ROOT,
                "-B",
                build,
                "-G",
                "Ninja",
                "-DCMAKE_BUILD_TYPE=Release",
                "-DLASERNET_PYTHON=ON",
                f"-DPython_EXECUTABLE={sys.executable}",
                "-DLASERNET_BUILD_TESTS=OFF",
                "-DLASERNET_BUILD_BENCH=OFF",
            ],
            check=True,
        )
        subprocess.run(["cmake", "--build", build, "--target", "lasernet_python"], check=True)
        built = glob.glob(os.path.join(build, "python", "lasernet*.so"))
        if len(built) != 1:
            sys.exit(f"setup.py: expected one lasernet module in {build}/python, found {built}")
        target = self.get_ext_fullpath(ext.name)
        os.makedirs(os.path.dirname(target), exist_ok=True)
        shutil.copy(built[0], target)
        shutil.copy(os.path.join(ROOT, "tools", "python", "lasernet.pyi"), os.path.dirname(target))


setup(
    name="lasernet",
    version=version(),
    description="LaserNet LiDAR detection on the CPU with box uncertainty",
    ext_modules=[Extension("lasernet", sources=[])],
    cmdclass={"build_ext": CMakeBuild},
    zip_safe=False,
)
