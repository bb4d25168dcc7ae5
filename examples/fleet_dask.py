#!/usr/bin/env python3
"""Calibrate a fleet: every log in a folder, on a Dask cluster, through the magcal Python module.

    fleet_dask.py LOG_DIR OUTPUT_DIR [--workers N] [--scheduler ADDRESS] [--pattern '*.csv']
                  [--method ml] [--model auto] [--robust auto] [--field-strength F]

Each log is read (magcal.read) and fitted (magcal.fit) on a Dask worker; each accepted
calibration is written atomically to OUTPUT_DIR/NAME.json (NAME: the log's file name without its
extension; a poor one only with --accept-poor), the same record `magcal batch` writes, and
OUTPUT_DIR/summary.csv lists every log with the columns of `magcal batch`'s summary
(docs/fleet.md). One bad log never stops the others. Exit code as `magcal batch`: 0 when every
log was written with a verdict better than poor, else the highest of 3 (unreadable), 4 (refused),
5 (not written), 6 (poor).

Without --scheduler a LocalCluster of --workers processes (one thread each) runs on this machine.
With --scheduler tcp://HOST:8786 the same script runs on a multi-machine cluster: that address is
the only change, given workers that can `import magcal` (installed, or PYTHONPATH set for them)
and LOG_DIR and OUTPUT_DIR at the same path on a file system they all share.
"""
import argparse
import csv
import io
import os
import pathlib
import sys
import tempfile

EXIT_OK, EXIT_INPUT, EXIT_REFUSED, EXIT_OUTPUT, EXIT_POOR = 0, 3, 4, 5, 6
COLUMNS = ["file", "status", "verdict", "hard_iron_x", "hard_iron_y", "hard_iron_z",
           "field_strength", "residual_std_percent", "coverage_percent", "refusal", "reason",
           "calibration"]


def number(x):
    """A float as `magcal batch` writes it (the shortest text that reads back the same)."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


def calibrate_one(path, output_dir, options, accept_poor):
    """Runs on a worker: read, fit, write; the log's summary row as a dict (and its exit code)."""
    import magcal  # on the worker

    row = dict.fromkeys(COLUMNS, "")
    row["file"] = path
    try:
        data = magcal.read(path)
        result = magcal.fit(data["mag"], name=path, columns=data["columns"], **options)
    except magcal.Refused as e:
        row.update(status="refused", refusal=e.kind, reason=e.reason)
        return row, EXIT_REFUSED
    except magcal.InputError as e:
        row.update(status="unreadable", reason=str(e))
        return row, EXIT_INPUT
    q = result.quality
    b = result.hard_iron
    row.update(verdict=result.verdict, hard_iron_x=number(b[0]), hard_iron_y=number(b[1]),
               hard_iron_z=number(b[2]), field_strength=number(result.field_strength),
               residual_std_percent=number(q["residual_std_percent"]),
               coverage_percent=number(q["coverage_percent"]) if "coverage_percent" in q else "")
    poor = result.verdict == "poor"
    if poor:
        row["reason"] = next((r for r in result.reasons if r.startswith("poor")), "")
        if not accept_poor:
            row["status"] = "poor"
            return row, EXIT_POOR
    target = os.path.join(output_dir, pathlib.Path(path).stem + ".json")
    try:
        result.save(target)
    except (OSError, RuntimeError) as e:
        row.update(status="not_written", reason=str(e))
        return row, EXIT_OUTPUT
    row.update(status="written", calibration=target)
    return row, EXIT_POOR if poor else EXIT_OK


def write_summary(path, rows):
    """The summary CSV, written atomically (a temporary file in the same folder, then renamed)."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), prefix=".summary-")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text.getvalue())
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("log_dir")
    p.add_argument("output_dir")
    p.add_argument("--workers", type=int, default=os.cpu_count(), help="LocalCluster processes")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (tcp://HOST:8786)")
    p.add_argument("--pattern", default="*.csv")
    p.add_argument("--method", default="ml")
    p.add_argument("--model", default="auto")
    p.add_argument("--robust", default="auto")
    p.add_argument("--field-strength", type=float)
    p.add_argument("--dip", type=float)
    p.add_argument("--tasks", type=int, default=0, help="chunks per ml pass (0: one per core)")
    p.add_argument("--accept-poor", action="store_true")
    p.add_argument("-q", "--quiet", action="store_true")
    a = p.parse_args(argv)

    from dask.distributed import Client, LocalCluster

    files = sorted(str(f) for f in pathlib.Path(a.log_dir).glob(a.pattern) if f.is_file())
    if not files:
        print(f"fleet_dask: no {a.pattern} files in {a.log_dir}", file=sys.stderr)
        return 2
    stems = {}
    for f in files:
        stem = pathlib.Path(f).stem
        if stem in stems:
            print(f"fleet_dask: {stems[stem]} and {f} would both be written to {stem}.json",
                  file=sys.stderr)
            return 2
        stems[stem] = f
    os.makedirs(a.output_dir, exist_ok=True)
    options = {"method": a.method, "model": a.model, "robust": a.robust,
               "field_strength": a.field_strength, "dip": a.dip, "tasks": a.tasks}

    if a.scheduler:
        client, cluster = Client(a.scheduler), None
    else:
        cluster = LocalCluster(n_workers=a.workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        futures = client.map(calibrate_one, files, output_dir=a.output_dir, options=options,
                             accept_poor=a.accept_poor, pure=False)
        results = client.gather(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()

    rows = [row for row, _ in results]
    code = max(c for _, c in results)
    summary = os.path.join(a.output_dir, "summary.csv")
    try:
        write_summary(summary, rows)
    except OSError as e:
        print(f"fleet_dask: error: the summary: {e}", file=sys.stderr)
        return EXIT_OUTPUT
    if not a.quiet:
        counts = {}
        for r in rows:
            key = r["verdict"] if r["status"] == "written" else r["status"]
            counts[key] = counts.get(key, 0) + 1
        parts = ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
        print(f"fleet_dask: {len(files)} files: {parts}; summary {summary}", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
