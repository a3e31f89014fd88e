#!/usr/bin/env bash
# The detection path under valgrind's memcheck: lasernet-detect on a small converted model and a
# sweep, JSON and KITTI output, 1 and 2 threads. Any memcheck error or a definite/indirect leak fails.
#   detect_memcheck.sh SOURCE_DIR WORK_DIR LASERNET_CONVERT LASERNET_DETECT
set -euo pipefail
source="$1" work="$2" convert="$3" detect="$4"
rm -rf "$work" && mkdir -p "$work"
/usr/bin/python3 - "$work" "$source" <<'PY'
import json, sys
import numpy as np
work, source = sys.argv[1], sys.argv[2]
config = json.load(open(f"{source}/models/lasernet-64x512.json"))
config["input"].update(height=16, width=64)
for name in config["modules"]:
    config["modules"][name] = {"width": 4, "blocks": 1}
json.dump(config, open(f"{work}/small.json", "w"))
rng = np.random.default_rng(1)
n = 5000
r, az, el = rng.uniform(3, 60, n), rng.uniform(-0.8, 0.8, n), rng.uniform(-0.4, 0.03, n)
points = np.stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el), rng.uniform(0, 1, n)], 1)
points[::97, 0] = np.nan
points.astype(np.float32).tofile(f"{work}/sweep.bin")
PY
/usr/bin/python3 "$source/tools/reference/lasernet_reference.py" checkpoint --config "$work/small.json" --out "$work/small.pt"
"$convert" --checkpoint "$work/small.pt" --config "$work/small.json" --output "$work/small.lnw" > /dev/null
for args in "--threads 1" "--threads 2 --format kitti --profile"; do
  # OpenMP's thread pool is still alive at exit; only definite and indirect leaks are ours.
  valgrind --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=definite,indirect --show-leak-kinds=definite,indirect \
    --quiet "$detect" --model "$work/small.lnw" --input "$work/sweep.bin" $args > "$work/out.txt"
  echo "memcheck clean: lasernet-detect $args ($(wc -l < "$work/out.txt") output lines)"
done
