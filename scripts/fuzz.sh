#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, ASan + UBSan) in build-fuzz/ and runs each for SECONDS
# (default 60), two at a time (MAGCAL_FUZZ_PARALLEL=N for another count). Fails when any fuzzer
# found a crash, hang, leak or property violation; the input that caused it is left in
# build-fuzz/artifacts/ (add it to fuzz/regressions/TARGET/).
#
#   ./scripts/fuzz.sh [SECONDS]
#
# Seeds: tests/data/reader, tests/bad_input and the regression inputs for the sample reader;
# tests/data/json, the calibrations in tests/bad_input and the regressions for the JSON loader;
# tests/data/ulog (fuzz/make_ulog_seeds.py) and the regressions for the ULog reader;
# fuzz/seeds/fuzz_dataflash_reader (prefixes of the real logs) and its regressions for the
# DataFlash reader.
# The corpus grown by earlier runs is kept in build-fuzz/corpus/TARGET.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
command -v clang++ > /dev/null || { echo "fuzz: clang++ is missing (scripts/setup.sh installs it)"; exit 1; }
mkdir -p build-fuzz
CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMAGCAL_BUILD_FUZZERS=ON \
  -DMAGCAL_BUILD_TESTS=OFF -DMAGCAL_BUILD_BENCH=OFF -DMAGCAL_BUILD_EXAMPLES=OFF \
  -DMAGCAL_BUILD_PYTHON=OFF \
  -DMAGCAL_INSTALL=OFF > build-fuzz/configure.log 2>&1 ||
  { cat build-fuzz/configure.log; exit 1; }
cmake --build build-fuzz -j2 --target fuzz_sample_reader fuzz_calibration_json fuzz_serial_capture \
  fuzz_ulog_reader fuzz_dataflash_reader

seeds_fuzz_sample_reader=(tests/data/reader tests/bad_input fuzz/regressions/fuzz_sample_reader)
seeds_fuzz_calibration_json=(tests/data/json fuzz/regressions/fuzz_calibration_json)
seeds_fuzz_serial_capture=(tests/data/serial)
seeds_fuzz_ulog_reader=(tests/data/ulog fuzz/regressions/fuzz_ulog_reader)
seeds_fuzz_dataflash_reader=(fuzz/seeds/fuzz_dataflash_reader fuzz/regressions/fuzz_dataflash_reader)
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
mkdir -p build-fuzz/artifacts
# fuzz_one TARGET: prepares TARGET's seeds, runs it for SECONDS, prints its summary; its exit
# status is the fuzzer's.
fuzz_one() {
  local target=$1 corpus=build-fuzz/corpus/$1 seeds=build-fuzz/seeds/$1 status=0
  rm -rf "$seeds"
  mkdir -p "$corpus" "$seeds"
  local -n dirs=seeds_$target
  for d in "${dirs[@]}"; do
    if [ -d "$d" ]; then find "$d" -type f ! -name '*.md' ! -name '*.tsv' -exec cp {} "$seeds"/ \;; fi
  done
  if [ "$target" = fuzz_calibration_json ]; then cp tests/bad_input/*.json "$seeds"/; fi
  ./build-fuzz/fuzz/$target -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -max_len=65536 -print_final_stats=1 -artifact_prefix=build-fuzz/artifacts/$target- \
    "$corpus" "$seeds" > "build-fuzz/$target.log" 2>&1 || status=$?
  {
    echo "== $target: ${seconds} s, $(ls "$seeds" | wc -l) seeds, $(ls "$corpus" | wc -l) in the corpus"
    grep -E '^#[0-9]+[[:space:]]+(INITED|DONE)|^stat::(number_of_executed_units|average_exec_per_sec|peak_rss_mb)' \
      "build-fuzz/$target.log" || true
    if [ "$status" -ne 0 ]; then
      echo "fuzz: $target failed (exit $status); see build-fuzz/$target.log and build-fuzz/artifacts/"
      tail -n 40 "build-fuzz/$target.log"
    fi
  } > "build-fuzz/$target.summary"
  return "$status"
}

# Two fuzzers at a time (one per core of the CI machine): each still gets SECONDS of its own.
targets=(fuzz_sample_reader fuzz_calibration_json fuzz_serial_capture fuzz_ulog_reader
         fuzz_dataflash_reader)
parallel=${MAGCAL_FUZZ_PARALLEL:-2}
failed=0
running=0
for target in "${targets[@]}"; do
  if ((running >= parallel)); then
    wait -n || failed=1
    running=$((running - 1))
  fi
  fuzz_one "$target" &
  running=$((running + 1))
done
while ((running > 0)); do
  wait -n || failed=1
  running=$((running - 1))
done
for target in "${targets[@]}"; do cat "build-fuzz/$target.summary"; done
if ((failed)); then
  echo "fuzz: a fuzzer failed (its summary above)"
  exit 1
fi
echo "fuzz: no failures"
