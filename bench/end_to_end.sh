#!/usr/bin/env bash
# End-to-end timing of `magcal fit` on a 1,000,000-row synthetic recording, with `wc -l` on the
# same file as the I/O floor. Prints the median of RUNS wall times and the peak RSS of each method.
# Usage: bench/end_to_end.sh [ROWS] [RUNS]     (after scripts/setup.sh; figures: docs/performance.md)
set -euo pipefail
cd "$(dirname "$0")/.."
rows=${1:-1000000}
runs=${2:-5}
file=${TMPDIR:-/tmp}/magcal_e2e_${rows}.csv
[ -x build/magcal ] && [ -x build/bench/make_synthetic ] || { echo "run scripts/setup.sh first"; exit 1; }
command -v /usr/bin/time > /dev/null || { echo "needs GNU time (Debian package 'time')"; exit 1; }
[ -f "$file" ] || build/bench/make_synthetic "$rows" "$file" 1
echo "file: $file ($(stat -c %s "$file") bytes, $rows rows); $runs runs each; machine: $(nproc) cores, $(uname -m)"

median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }

measure() {  # label, command...
  local label=$1; shift
  local times=() rss=0
  for _ in $(seq "$runs"); do
    /usr/bin/time -f "%e %M" -o /tmp/magcal_e2e_time "$@" > /dev/null
    read -r t m < /tmp/magcal_e2e_time
    times+=("$t"); ((m > rss)) && rss=$m
  done
  printf '%-28s median %6.3f s   peak RSS %6.1f MB\n' "$label" \
    "$(printf '%s\n' "${times[@]}" | median)" "$(echo "$rss / 1024" | bc -l)"
}

measure "wc -l (I/O floor)" wc -l "$file"
measure "fit --method minmax" build/magcal fit -q --method minmax "$file"
measure "fit --method ellipsoid-rls" build/magcal fit -q --method ellipsoid-rls "$file"
measure "fit --method sphere-newton" build/magcal fit -q --method sphere-newton "$file"
measure "fit --method ellipsoid" build/magcal fit -q --method ellipsoid "$file"
measure "fit --model full" build/magcal fit -q --model full "$file"
measure "fit (default: ml auto)" build/magcal fit -q "$file"
