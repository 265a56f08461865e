#!/usr/bin/env bash
# The install space runs (docs/interfaces.md §5, "Install space"): ./rescue test runs this after
# `catkin_make install`, in an environment with nothing of the checkout (env -i): it sources
# INSTALL/setup.bash only, checks that rescue_vslam resolves to INSTALL/share, then plays
# FRAMES frames of the scenario folder SCENARIO through `roslaunch rescue_vslam rescue.launch`
# (its defaults: the installed model, out_dir under $ROS_HOME) on a master of its own, and
# checks that the launch ends with the camera and that the run's files are under $ROS_HOME.
# The nodes run on the python3 first on PATH (the installed scripts say #!/usr/bin/env python3):
# PATH must hold the Python environment with the pip packages (./rescue test: the venv's bin).
# usage: test/install_smoke.sh INSTALL SCENARIO   (ROS_HOME must be set, and empty)
set -eo pipefail
install="$1" scenario="$2" frames="${FRAMES:-20}"
fail() { printf 'install smoke test: FAIL: %s\n' "$*" >&2; exit 1; }
[ -f "$install/setup.bash" ] || fail "no $install/setup.bash"
[ -n "$ROS_HOME" ] || fail "ROS_HOME not set"
# shellcheck disable=SC1091
source "$install/setup.bash"
share=$(rospack find rescue_vslam) || fail "rospack does not find rescue_vslam"
[ "$(realpath "$share")" = "$(realpath "$install/share/rescue_vslam")" ] \
  || fail "rescue_vslam resolves to $share, not the install space"
if links=$(find "$install" -type l | grep .); then fail "links in the install space: $links"; fi
port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
export ROS_MASTER_URI="http://127.0.0.1:$port" YOLO_OFFLINE=1 YOLO_CONFIG_DIR="$ROS_HOME/ultralytics"
cd "$(mktemp -d)"   # nowhere near the checkout: relative paths must not matter
start=$(date +%s)
if ! timeout 150 roslaunch -p "$port" rescue_vslam rescue.launch device:="$scenario/images" \
      camera_info:="$scenario/camera_info.yaml" rate:=5 max_frames:="$frames" \
      >"$ROS_HOME/launch.log" 2>&1; then
  tail -n 40 "$ROS_HOME/launch.log" >&2; fail "rescue.launch did not end cleanly"
fi
run="$ROS_HOME/rescue_vslam/robot/latest"
[ -d "$run" ] || { tail -n 40 "$ROS_HOME/launch.log" >&2; fail "no run folder $run"; }
grep -q "REQUIRED process \[camera_node" "$ROS_HOME/launch.log" || fail "the launch did not end with the camera"
head -n 1 "$run/recommendations.csv" | grep -q '^frame,rank,sector,cx,cy,' || fail "no recommendations.csv in $run"
[ -s "$run/annotated.mp4" ] || fail "no annotated.mp4 in $run"
# every image reached the recorder; it records those the detector took (latest only)
grep -aEq "recorder_node: [1-9][0-9]* frame\(s\) recorded of $frames images" "$ROS_HOME/launch.log" \
  || fail "the recorder did not see the $frames images: $(grep -a 'frame(s) recorded' "$ROS_HOME/launch.log")"
[ -f "$run/trajectory_tum.txt" ] || fail "no trajectory_tum.txt in $run"
grep -q "detector_node: model $install/share/rescue_vslam/models/" "$ROS_HOME/launch.log" \
  || fail "the detector did not load the installed model"
ls "$ROS_HOME"/log/latest/*.log >/dev/null 2>&1 || fail "no node logs in $ROS_HOME/log"
printf 'install smoke test: ok (%s frames, %d s; outputs in %s)\n' "$frames" "$(( $(date +%s) - start ))" "$run"
