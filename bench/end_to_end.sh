#!/usr/bin/env bash
# End-to-end timing of `magcal fit` on a 1,000,000-row recording written by `magcal simulate`, with
# `wc -l` on the same file in the same run as the I/O floor. Prints the median of RUNS wall times,
# the peak RSS of each command and the ratio of each median to the floor's.
# Usage: bench/end_to_end.sh [ROWS] [RUNS]     (BUILD_DIR default build/; figures:
# docs/performance.md)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
rows=${1:-1000000}
runs=${2:-5}
file=${TMPDIR:-/tmp}/magcal_e2e_${rows}.csv
[ -x "$build/magcal" ] || { echo "build $build/magcal first (scripts/setup.sh)"; exit 1; }
command -v /usr/bin/time > /dev/null || { echo "needs GNU time (Debian package 'time')"; exit 1; }
# A tumble recording (known hard iron, random full soft iron of axis ratio 1.5, 1 % noise), its
# numbers printed with 2 decimals as a driver would: mx,my,mz,ax,ay,az and the truth columns.
"$build/magcal" simulate -o "$file" --samples "$rows" --seed 1 --field 1075 --noise-percent 1 \
  --decimals 2
echo "file: $file ($(stat -c %s "$file") bytes, $rows rows, written by magcal simulate);" \
  "$runs runs each; machine: $(nproc) cores, $(uname -m)"

median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }

floor=""
measure() {  # label, command...
  local label=$1; shift
  local times=() rss=0
  # Wall time of the bare command from bash's microsecond clock (GNU time's %e has 10 ms steps,
  # about as long as `wc -l` takes here, and its own fork would be timed too); then one more run
  # under GNU time for the peak RSS.
  for _ in $(seq "$runs"); do
    # magcal fit exits 6 when it fits but rates the result poor (minmax on soft iron): still timed.
    local rc=0 t0 t1
    t0=$EPOCHREALTIME
    "$@" > /dev/null 2> /tmp/magcal_e2e_err || rc=$?
    t1=$EPOCHREALTIME
    if [ "$rc" -ne 0 ] && [ "$rc" -ne 6 ]; then cat /tmp/magcal_e2e_err; exit "$rc"; fi
    times+=("$(echo "$t1 - $t0" | bc -l)")
  done
  /usr/bin/time -f "%M" -o /tmp/magcal_e2e_time "$@" > /dev/null 2>&1 || true
  rss=$(tail -n 1 /tmp/magcal_e2e_time)  # GNU time may add an exit-status line before it
  local med
  med=$(printf '%s\n' "${times[@]}" | median)
  [ -n "$floor" ] || floor=$med
  printf '%-30s median %7.4f s   peak RSS %6.1f MB   %6.1fx wc -l\n' "$label" "$med" \
    "$(echo "$rss / 1024" | bc -l)" "$(echo "$med / ($floor + 0.0000001)" | bc -l)"
}

measure "wc -l (I/O floor)" wc -l "$file"
measure "fit --method minmax" "$build/magcal" fit -q --method minmax "$file"
measure "fit --method ellipsoid-rls" "$build/magcal" fit -q --method ellipsoid-rls "$file"
measure "fit --method sphere-newton" "$build/magcal" fit -q --method sphere-newton "$file"
measure "fit --method ellipsoid" "$build/magcal" fit -q --method ellipsoid "$file"
measure "fit --model full" "$build/magcal" fit -q --model full "$file"
measure "fit (default: ml auto)" "$build/magcal" fit -q "$file"
