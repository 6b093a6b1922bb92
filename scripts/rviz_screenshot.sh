#!/bin/bash
# Runs rviz with the shipped config under a private Xvfb while a bag plays
# through flock_slam_node (or, with `flock`, the three-robot bag through three
# flock agents: flock_replay.launch), and saves a screenshot.
#   scripts/rviz_screenshot.sh [OUT.png] [SECONDS] [single|flock]   (default docs/rviz.png, 45, single)
# Needs rviz, xvfb and imagemagick (make screenshot installs them).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/docs/rviz.png}
seconds=${2:-45}
mode=${3:-single}
export PATH="/usr/bin:/bin:$PATH" ROS_IP=127.0.0.1 ROS_MASTER_URI=http://127.0.0.1:11511 ROS_HOME="$root/.ws/ros_home"
set +u
# shellcheck disable=SC1091
source "$root/.ws/devel/setup.bash"
set -u
display=:99
Xvfb $display -screen 0 1280x1024x24 -nolisten tcp >/dev/null 2>&1 &
xvfb=$!
trap 'kill $launch $xvfb 2>/dev/null || true' EXIT
sleep 2
if [[ $mode == flock ]]; then
  bag=bags/sim_three.bag
  DISPLAY=$display roslaunch -p 11511 flock_slam flock_replay.launch rviz:=true seed:=1 \
    >"$root/.ws/rviz_screenshot.log" 2>&1 &
else
  bag=bags/sim_single.bag
  DISPLAY=$display roslaunch -p 11511 flock_slam replay.launch bag:="$root/$bag" \
    scan_topic:=/robot1/scan base_frame:=robot1/base_link odom_frame:=robot1/odom rate:=0.5 rviz:=true \
    >"$root/.ws/rviz_screenshot.log" 2>&1 &
fi
launch=$!
echo "rviz_screenshot: playing $bag for ${seconds} s under Xvfb $display"
sleep "$seconds"
DISPLAY=$display import -window root "$out"
echo "rviz_screenshot: saved $out"
