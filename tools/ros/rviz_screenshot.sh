#!/usr/bin/env bash
# The README's RViz picture (docs/images/rviz.png): a roscore of its own on a free loopback port,
# lasernet_ros_node on the sample sweep (tools/ros/publish_sweep.py), RViz with
# tools/ros/lasernet.rviz on a virtual display (Xvfb, software OpenGL), one screenshot of it.
# Needs rviz, xvfb and imagemagick (not in install-deps.sh: nothing else needs them):
#   apt-get install rviz xvfb imagemagick
# usage: bash tools/ros/rviz_screenshot.sh BUILD OUT.png [SWEEP.bin] [MODEL.lnw]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
build="$(cd "${1:?usage: rviz_screenshot.sh BUILD OUT.png [SWEEP.bin] [MODEL.lnw]}" && pwd)"
out="${2:?usage: rviz_screenshot.sh BUILD OUT.png [SWEEP.bin] [MODEL.lnw]}"
sweep="${3:-$root/models/sample/000000.bin}"
model="${4:-$root/models/lasernet-small.lnw}"
for program in roscore rviz Xvfb import; do
  command -v "$program" > /dev/null || { echo "rviz_screenshot: $program is missing (apt-get install rviz xvfb imagemagick)" >&2; exit 2; }
done
port="$(/usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
scratch="$(mktemp -d)"
export ROS_MASTER_URI="http://127.0.0.1:$port" ROS_IP=127.0.0.1 ROS_HOME="$scratch" ROS_LOG_DIR="$scratch/log"
export DISPLAY=":$((port % 1000 + 100))" LIBGL_ALWAYS_SOFTWARE=1
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill -INT "$pid" 2> /dev/null || true; done
  sleep 1
  for pid in "${pids[@]}"; do kill -KILL "$pid" 2> /dev/null || true; done
  rm -rf "$scratch"
}
trap cleanup EXIT
Xvfb "$DISPLAY" -screen 0 1400x900x24 -nolisten tcp > "$scratch/xvfb.log" 2>&1 &
pids+=($!)
disown
roscore -p "$port" > "$scratch/roscore.log" 2>&1 &
pids+=($!)
disown
for _ in $(seq 100); do rostopic list > /dev/null 2>&1 && break; sleep 0.2; done
rostopic list > /dev/null 2>&1 || { echo "rviz_screenshot: roscore did not start ($scratch/roscore.log)" >&2; exit 1; }
"$build/tools/ros/lasernet_ros_node" "_model:=$model" _threads:=2 > "$scratch/node.log" 2>&1 &
pids+=($!)
disown
rviz -d "$root/tools/ros/lasernet.rviz" > "$scratch/rviz.log" 2>&1 &
pids+=($!)
disown
/usr/bin/python3 "$root/tools/ros/publish_sweep.py" "$sweep" --rate 2 > "$scratch/publish.log" 2>&1 &
pids+=($!)
disown
# RViz starts, subscribes and draws within seconds on a software renderer; wait for the node's
# first answer, then give RViz a few frames.
for _ in $(seq 150); do grep -q "objects in" "$scratch/node.log" 2> /dev/null && break; sleep 0.2; done
sleep 8
import -display "$DISPLAY" -window root "$out"
echo "rviz_screenshot: $out"
