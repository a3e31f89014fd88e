#!/usr/bin/env bash
# The detection path under valgrind's memcheck: lasernet-detect on a small converted model and a
# sweep, JSON and KITTI output, 1 and 2 threads. Any memcheck error or a definite/indirect leak fails.
#   detect_memcheck.sh SOURCE_DIR WORK_DIR LASERNET_CONVERT LASERNET_DETECT
set -euo pipefail
source="$1" work="$2" convert="$3" detect="$4"
rm -rf "$work" && mkdir -p "$work"
/usr/bin/python3 "$source/tests/support/small_detector_fixture.py" --source "$source" --out "$work" \
  --height 16 --columns 64 --width 4 --points 5000 --seed 1 --nan-every 97
/usr/bin/python3 "$source/tools/reference/lasernet_reference.py" checkpoint --config "$work/small.json" --out "$work/small.pt"
"$convert" --checkpoint "$work/small.pt" --config "$work/small.json" --output "$work/small.lnw" > /dev/null
for args in "--threads 1" "--threads 2 --format kitti --profile"; do
  # OpenMP's thread pool is still alive at exit; only definite and indirect leaks are ours.
  valgrind --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=definite,indirect --show-leak-kinds=definite,indirect \
    --quiet "$detect" --model "$work/small.lnw" --input "$work/sweep.bin" $args > "$work/out.txt"
  echo "memcheck clean: lasernet-detect $args ($(wc -l < "$work/out.txt") output lines)"
done
