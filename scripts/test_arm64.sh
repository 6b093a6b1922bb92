#!/bin/bash
# make test-arm64: cross-builds the ROS-free core and its unit tests for
# aarch64 with Debian's cross toolchain and runs them under qemu-user.
# Installs what it needs (arm64 multiarch: yaml-cpp and three OpenCV modules).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${FLOCK_ARM64_BUILD:-$root/.arm64}"
results="${FLOCK_ARM64_RESULTS:-$build/results}"  # arm64-NAME.xml per test binary
jobs="${JOBS:-2}"

sudo=()
[[ $(id -u) -eq 0 ]] || sudo=(sudo)
if ! dpkg --print-foreign-architectures | grep -qx arm64; then
  echo "test-arm64: enabling the arm64 architecture for multiarch packages"
  "${sudo[@]}" dpkg --add-architecture arm64
  "${sudo[@]}" apt-get update -q
fi
# Runtime libraries (multiarch, co-installable with the native ones) by apt;
# the -dev packages unpacked into a private sysroot: installing them would
# remove their amd64 twins, which the ROS build needs.
runtime=(libyaml-cpp0.7 libopencv-core406 libopencv-imgproc406 libopencv-flann406 libopencv-features2d406)
dev=(libyaml-cpp-dev libopencv-core-dev libopencv-imgproc-dev libopencv-flann-dev libopencv-features2d-dev)
"$root/scripts/install_deps.sh" cmake make file g++-aarch64-linux-gnu qemu-user googletest nlohmann-json3-dev "${runtime[@]/%/:arm64}"
sysroot="$build/sysroot"
if [[ ! -f "$sysroot/.complete" ]]; then
  echo "test-arm64: unpacking ${runtime[*]} ${dev[*]} (arm64) into $sysroot"
  rm -rf "$sysroot" "$build/debs"
  mkdir -p "$sysroot" "$build/debs"
  (cd "$build/debs" && apt-get download -q "${runtime[@]/%/:arm64}" "${dev[@]/%/:arm64}" >download.log 2>&1) ||
    { cat "$build/debs/download.log"; exit 1; }
  for deb in "$build"/debs/*.deb; do dpkg-deb -x "$deb" "$sysroot"; done
  touch "$sysroot/.complete"
fi

echo "test-arm64: configuring and building in $build"
mkdir -p "$build"
cmake -S "$root/arm64" -B "$build" -DCMAKE_TOOLCHAIN_FILE="$root/arm64/aarch64-linux-gnu.cmake" \
  -DFLOCK_ARM64_SYSROOT="$sysroot" -DFLOCK_ARM64_RESULTS="$results" >"$build.log" 2>&1 \
  || { tail -n 30 "$build.log"; exit 1; }
cmake --build "$build" -j"$jobs" >>"$build.log" 2>&1 || { grep -E 'error|Error' "$build.log" | head -n 30; exit 1; }
echo "test-arm64: $(file -b "$build/slam_test" | cut -d, -f1-2)"
echo "test-arm64: running the unit tests under qemu-aarch64"
mkdir -p "$results"
rm -f "$results"/arm64-*.xml
cd "$build"
status=0
if [[ -n "${FLOCK_ARM64_RESULTS:-}" ]]; then
  # Inside make test: its own closing line counts these; ctest's log aside.
  ctest -j"$jobs" --output-on-failure >ctest.out 2>&1 || status=$?
  grep -E '^ *[0-9]+/[0-9]+ Test' ctest.out | sed 's/^/test-arm64: /'
  [[ $status -eq 0 ]] || tail -n 60 ctest.out
  exit $status
fi
ctest -j"$jobs" --output-on-failure | tee ctest.out || status=$?
# The closing line CI and make test print: N passed, N failed.
sed -nE 's/.* tests passed, ([0-9]+) tests failed out of ([0-9]+).*/\2 \1/p' ctest.out |
  while read -r total failed; do echo "$((total - failed)) passed, $failed failed"; done
exit $status
