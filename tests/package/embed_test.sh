#!/usr/bin/env bash
# Installs the build into a scratch prefix, builds examples/embed against the installed package
# (CMake config) and against pkg-config, and runs both on a small converted model and a sweep.
#   embed_test.sh BUILD_DIR SOURCE_DIR WORK_DIR LASERNET_CONVERT [TOOLCHAIN_FILE C_COMPILER EMULATOR...]
# A cross build passes its toolchain file, the target's C compiler and the emulator that runs the
# target's programs, so the consumer is built and run as one on the target would be.
set -euo pipefail
build="$1" source="$2" work="$3" convert="$4"
shift 4
toolchain=() c_compiler=cc emulator=()
if [ $# -gt 0 ]; then
  toolchain=(-DCMAKE_TOOLCHAIN_FILE="$1")
  c_compiler="$2"
  shift 2
  emulator=("$@")
fi
rm -rf "$work" && mkdir -p "$work"
cmake --install "$build" --prefix "$work/install" > "$work/install.log"
# LaserNet_DIR rather than CMAKE_PREFIX_PATH: a toolchain file confines package searches to the
# target's root, where the scratch prefix is not.
cmake -S "$source/examples/embed" -B "$work/embed" "${toolchain[@]}" \
  -DLaserNet_DIR="$work/install/lib/cmake/LaserNet" > "$work/configure.log"
cmake --build "$work/embed" > "$work/build.log"
PKG_CONFIG_PATH="$work/install/lib/pkgconfig" "$c_compiler" "$source/examples/embed/main.c" \
  $(PKG_CONFIG_PATH="$work/install/lib/pkgconfig" pkg-config --cflags --libs lasernet) -o "$work/embed_pkgconfig"

/usr/bin/python3 "$source/tests/support/small_detector_fixture.py" --source "$source" --out "$work" \
  --height 32 --columns 128 --width 8 --points 20000 --seed 0
/usr/bin/python3 "$source/tools/reference/lasernet_reference.py" checkpoint --config "$work/small.json" \
  --out "$work/small.pt" --layout state_dict --embed-config
"$convert" --checkpoint "$work/small.pt" --output "$work/small.lnw" > /dev/null
for exe in "$work/embed/embed_detect" "$work/embed_pkgconfig"; do
  out="$("${emulator[@]}" "$exe" "$work/small.lnw" "$work/sweep.bin" 2)"
  echo "$out" | head -3
  echo "$out" | grep -q "20000 points, [0-9]* detections" || { echo "FAIL: $exe printed no detection summary"; exit 1; }
done
# Where the build made the Python module, cmake --install put it under the prefix, importable there.
if [ -e "$build/python" ] && [ ${#emulator[@]} -eq 0 ]; then
  site="$(find "$work/install/lib" -name 'lasernet*.so' -printf '%h\n' | head -1)"
  [ -n "$site" ] && [ -e "$site/lasernet.pyi" ] || { echo "FAIL: no lasernet module and stub under $work/install/lib"; exit 1; }
  (cd / && PYTHONPATH="$site" /usr/bin/python3 -c "import lasernet, sys; assert lasernet.__file__.startswith(sys.argv[1]), lasernet.__file__; print('installed module', lasernet.__file__, len(lasernet.Detector(sys.argv[2], threads=1).detect(lasernet.read_kitti_bin(sys.argv[3]))), 'detections')" "$site" "$work/small.lnw" "$work/sweep.bin")
fi
echo "installed package: CMake config and pkg-config consumers both ran"
