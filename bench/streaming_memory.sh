#!/usr/bin/env bash
# Peak memory of `magcal fit` on streams of growing length, read from a pipe (nothing on disk):
# constant memory for the streaming method (ellipsoid-rls) and for ml in its bounded-memory mode
# (--max-samples: a coverage-balanced selection). Figures go to docs/reliability.md.
#
#   bench/streaming_memory.sh [BUILD_DIR] [ROWS...]     (default rows: 1e6 1e7; add 100000000)
set -euo pipefail
build=${1:-build}
shift || true
rows=("$@")
((${#rows[@]})) || rows=(1000000 10000000)
gen="$build/bench/make_synthetic"
exe="$build/magcal"
[ -x "$gen" ] && [ -x "$exe" ] || { echo "build $gen and $exe first" >&2; exit 2; }
printf '%-12s %-34s %10s %12s  %s\n' rows command seconds peak_rss_MB "hard iron b"
for n in "${rows[@]}"; do
  for cmd in "--method ellipsoid-rls --max-samples 200000" "--max-samples 200000"; do
    log=$(mktemp)
    start=$(date +%s.%N)
    # shellcheck disable=SC2086
    "$gen" "$n" /dev/stdout 7 | /usr/bin/time -v "$exe" fit - --json -q $cmd 2> "$log" > "$log.json" || true
    end=$(date +%s.%N)
    rss_kb=$(awk -F: '/Maximum resident set size/ {gsub(/ /, "", $2); print $2}' "$log")
    b=$(tr -d '\n ' < "$log.json" | sed -n 's/.*"hard_iron":\[\([^]]*\)\].*/\1/p')
    printf '%-12s %-34s %10.1f %12.1f  %s\n' "$n" "$cmd" "$(echo "$end - $start" | bc)" \
      "$(echo "$rss_kb / 1024" | bc -l)" "$b"
    rm -f "$log" "$log.json"
  done
done
echo "truth: b = (412, -233, 1017) counts, F = 1075 (bench/make_synthetic.cpp)"
