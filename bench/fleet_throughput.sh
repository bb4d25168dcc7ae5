#!/usr/bin/env bash
# Fleet throughput (docs/fleet.md): COUNT simulated logs of SAMPLES samples each (every log its own
# seed, hence its own hard and soft iron), calibrated by `magcal batch --jobs 1` and `--jobs 2`
# and by examples/fleet_dask.py on a LocalCluster of 1 and 2 workers, in this one run. Prints
# logs/s and samples/s per configuration, and checks that the four summaries agree.
#
#   bench/fleet_throughput.sh [BUILD_DIR] [COUNT] [SAMPLES]      (defaults: build 1000 20000)
#
# Needs the CLI and the Python module built in BUILD_DIR, and Debian's python3 with numpy and
# dask (PYTHON overrides the interpreter). The logs (about 1.2 MB each with 4 decimals) go to a
# temporary folder under TMPDIR, removed at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
count=${2:-1000}
samples=${3:-20000}
python=${PYTHON:-/usr/bin/python3}
magcal=$build/magcal
[ -x "$magcal" ] || { echo "fleet_throughput: $magcal is not built" >&2; exit 1; }
export PYTHONPATH=$PWD/$build/python${PYTHONPATH:+:$PYTHONPATH}
"$python" -c "import magcal, dask.distributed" ||
  { echo "fleet_throughput: $python cannot import magcal and dask.distributed" >&2; exit 1; }

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/logs"
echo "fleet_throughput: $count logs of $samples samples, $(nproc) cores, $(uname -m)" \
     "(load average $(cut -d' ' -f1-3 /proc/loadavg))"
start=$(date +%s.%N)
for ((i = 0; i < count; i++)); do
  printf '%s\0' "$i"
done | xargs -0 -P 2 -I{} "$magcal" simulate -o "$work/logs/log{}.csv" --samples "$samples" \
  --seed {} --decimals 4 --noise-percent 0.8
echo "fleet_throughput: simulated in $(echo "$(date +%s.%N) - $start" | bc) s," \
     "$(du -sh "$work/logs" | cut -f1)"

# run NAME COMMAND...: times one configuration; prints logs/s and samples/s.
run() {
  local name=$1
  shift
  local t0 t1 s
  t0=$(date +%s.%N)
  "$@" || true  # exit 6 for a poor log is a result, not a failure of the benchmark
  t1=$(date +%s.%N)
  s=$(echo "$t1 - $t0" | bc)
  printf 'fleet_throughput: %-20s %8.2f s  %8.2f logs/s  %10.0f samples/s\n' "$name" "$s" \
    "$(echo "$count / $s" | bc -l)" "$(echo "$count * $samples / $s" | bc -l)"
}
run "batch --jobs 1" "$magcal" batch "$work"/logs/*.csv -d "$work/batch1" --jobs 1 -q
run "batch --jobs 2" "$magcal" batch "$work"/logs/*.csv -d "$work/batch2" --jobs 2 -q
run "dask 1 worker" "$python" examples/fleet_dask.py "$work/logs" "$work/dask1" --workers 1 -q
run "dask 2 workers" "$python" examples/fleet_dask.py "$work/logs" "$work/dask2" --workers 2 -q

# The four runs found the same calibrations (statuses, verdicts and b to 1e-12).
"$python" - "$work" <<'EOF'
import csv, sys
work = sys.argv[1]
def rows(d):
    with open(f"{work}/{d}/summary.csv") as f:
        return {r["file"]: r for r in csv.DictReader(f)}
ref = rows("batch1")
for d in ("batch2", "dask1", "dask2"):
    other = rows(d)
    assert other.keys() == ref.keys(), d
    for k, r in ref.items():
        o = other[k]
        assert (o["status"], o["verdict"]) == (r["status"], r["verdict"]), (d, k)
        if r["hard_iron_x"]:
            assert abs(float(o["hard_iron_x"]) - float(r["hard_iron_x"])) <= 1e-12 * abs(float(r["hard_iron_x"])), (d, k)
statuses = {}
for r in ref.values():
    statuses[r["status"] + ("/" + r["verdict"] if r["verdict"] else "")] = statuses.get(r["status"] + ("/" + r["verdict"] if r["verdict"] else ""), 0) + 1
print("fleet_throughput: the four summaries agree;", ", ".join(f"{n} {k}" for k, n in sorted(statuses.items())))
EOF
