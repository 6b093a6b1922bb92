#!/bin/bash
# Runs every test of the package: GoogleTest and rostest through catkin's
# run_tests, the Python tests through pytest. Prints each runner's summary,
# then one closing line "N passed, N failed, N skipped"; exits non-zero if
# anything failed or no test ran. (catkin_make run_tests exits 0 even when
# tests fail: the verdict comes from the result files.)
set -uo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
ws="${FLOCK_WS:-$root/.ws}"  # another workspace of this tree: FLOCK_WS=DIR
results="$ws/build/test_results"
log="$ws/run_tests.log"
export PATH="/usr/bin:/bin:$PATH"
export ROS_IP=127.0.0.1
export ROS_MASTER_URI=http://127.0.0.1:11311
export ROS_HOME="$ws/ros_home"
set +u
# shellcheck disable=SC1091
source "$ws/devel/setup.bash"
set -u
rm -rf "$results"
mkdir -p "$results/flock_slam"

echo "== GoogleTest and rostest (catkin run_tests); full log: $log"
# One test at a time: the rostests replay bags at 1x, and two of them on two
# cores beside a CPU-heavy gtest fall behind the bag.
(cd "$ws" && catkin_make run_tests -j1) >"$log" 2>&1
build_status=$?
echo "(catkin run_tests: ${SECONDS} s)"; phase_start=$SECONDS
# Each gtest binary's own summary, and any failure it names.
grep -E '^\[==========\] .* ran\.|^\[  (PASSED|FAILED|SKIPPED) +\]|: Failure$|rostest|^ERROR|error:' "$log" | grep -v '^-- ' || true
if [[ $build_status -ne 0 ]]; then
  echo "run_tests: building or running the C++ tests failed (exit $build_status); last lines of the log:"
  tail -n 40 "$log"
fi

echo "== Python tests (pytest)"
/usr/bin/python3 -m pytest "$root/test/python" -q -p no:cacheprovider --durations=8 \
  --junitxml="$results/flock_slam/pytest-python.xml"
pytest_status=$?
echo "(pytest: $((SECONDS - phase_start)) s)"; phase_start=$SECONDS

echo "== The ROS-free core's unit tests cross-built for aarch64, under qemu-user (make test-arm64)"
FLOCK_ARM64_RESULTS="$results/flock_slam" "$root/scripts/test_arm64.sh"
arm64_status=$?
echo "(test-arm64: $((SECONDS - phase_start)) s)"

echo "== Results"
catkin_test_results "$results"
results_status=$?
/usr/bin/python3 "$root/scripts/test_summary.py" "$results" $([[ $build_status -ne 0 ]] && echo --runner-failed catkin_run_tests) \
  $([[ $arm64_status -ne 0 ]] && ! compgen -G "$results/flock_slam/arm64-*.xml" >/dev/null && echo --runner-failed test-arm64)

summary_status=$?

if [[ $build_status -ne 0 || $pytest_status -ne 0 || $arm64_status -ne 0 || $results_status -ne 0 || $summary_status -ne 0 ]]; then
  exit 1
fi
