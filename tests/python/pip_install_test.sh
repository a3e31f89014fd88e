#!/usr/bin/env bash
# pip's route to the module: python3 -m pip install --no-build-isolation builds it with Debian's
# setuptools, cmake, ninja and pybind11 alone (--no-index: nothing may be downloaded) into TARGET,
# from which it is imported, outside the source tree, and run on the sample sweep.
# usage: pip_install_test.sh SOURCE_DIR TARGET_DIR
set -euo pipefail
source_dir="$1" target="$2"
rm -rf "$target"
LASERNET_BUILD_DIR="$target-build" /usr/bin/python3 -m pip install -q --no-build-isolation --no-deps --no-index \
  --target "$target" "$source_dir"
cd /
PYTHONPATH="$target" /usr/bin/python3 - "$source_dir" "$target" <<'PY'
import sys

import lasernet

source, target = sys.argv[1], sys.argv[2]
assert lasernet.__file__.startswith(target), lasernet.__file__
found = lasernet.Detector(source + "/models/lasernet-small.lnw", threads=1).detect(
    lasernet.read_kitti_bin(source + "/models/sample/000000.bin"))
assert len(found) > 0, len(found)
print(f"pip-installed {lasernet.__file__}: {len(found)} detections on the sample sweep")
PY
