#!/bin/bash
# make fuzz: the map-decoder fuzz target (bench/fuzz/map_decoder_fuzz.cpp)
# built with clang's libFuzzer, AddressSanitizer and UndefinedBehaviorSanitizer,
# run for FUZZ_SECONDS (default 600) on a copy of test/corpus/map_decoder.
# Inputs that crash are left in out/fuzz/ (crash-*): copy them into the
# corpus as reject_* once fixed, and the corpus test keeps them fixed.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
ws="$root/.ws"
out="$root/out/fuzz"
seconds="${FUZZ_SECONDS:-600}"
export PATH="/usr/bin:/bin:$PATH"
gen="$ws/build/flock_slam/dds_gen"
if [[ ! -f "$gen/FlockWire.cxx" || ! -d "$ws/devel/include/flock_slam" ]]; then
  echo "fuzz: build first (make build): the generated messages and wire types are needed" >&2
  exit 1
fi
mkdir -p "$out/corpus"
cp -n "$root"/test/corpus/map_decoder/* "$out/corpus/" 2>/dev/null || true
echo "fuzz: building $out/map_decoder_fuzz (clang++, -fsanitize=fuzzer,address,undefined)"
clang++ -std=c++17 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
  -I "$root/include" -I "$ws/devel/include" -I "$gen" \
  "$root/bench/fuzz/map_decoder_fuzz.cpp" "$root/src/ros/dds/fuzz_entry.cpp" "$root/src/ros/dds/wire.cpp" \
  "$root/src/ros/map_msg.cpp" "$root/src/map/map_file.cpp" "$root/src/map/cell.cpp" "$gen/FlockWire.cxx" \
  -lroscpp_serialization -lrostime -lcpp_common -lfastcdr -o "$out/map_decoder_fuzz"
echo "fuzz: running for $seconds s on $(ls "$out/corpus" | wc -l) corpus inputs (log $out/fuzz.log)"
cd "$out"
set +e
./map_decoder_fuzz -max_total_time="$seconds" -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 \
  corpus "$root/test/corpus/map_decoder" >"$out/fuzz.log" 2>&1
status=$?
set -e
grep -E "^#[0-9]+ +DONE|stat::number_of_executed_units|stat::peak_rss_mb|ERROR|SUMMARY" "$out/fuzz.log" || true
if [[ $status -ne 0 ]]; then
  echo "fuzz: FAILED (exit $status): the input is in $out (crash-*/oom-*/timeout-*); see $out/fuzz.log"
  exit 1
fi
echo "fuzz: no crash in $seconds s"
