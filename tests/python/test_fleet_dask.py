"""examples/fleet_dask.py on 20 simulated device logs, each with its own truth, against the truth
and against `magcal batch` on the same files (slow: a Dask LocalCluster takes seconds to start)."""
import csv
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, assert_same, run_cli

DEVICES = 20


@pytest.mark.slow
def test_fleet_dask_matches_truth_and_batch_cli(cli, tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    # Each device its own hard and soft iron (seeded), field and noise; one planar log (offset-2d,
    # judged poor: not written) and one unreadable file, which must not stop the others.
    for i in range(DEVICES - 2):
        run_cli(cli, "simulate", "-o", logs / f"dev{i:02d}.csv", "--truth", tmp_path / f"dev{i:02d}.truth",
                "--samples", 4000, "--seed", 100 + i, "--field-strength", 20 + 3 * i,
                "--noise-percent", 0.5, "--soft-iron-ratio", 1.2 + 0.05 * i, "--decimals", 5)
    run_cli(cli, "simulate", "-o", logs / "dev18.csv", "--samples", 2000, "--seed", 7,
            "--motion", "planar")
    (logs / "dev19.csv").write_text("mx,my,mz\n1,2,3\n1,2,oops\n")

    dask_out, cli_out = tmp_path / "dask", tmp_path / "cli"
    env = dict(os.environ)
    p = subprocess.run([sys.executable, str(ROOT / "examples" / "fleet_dask.py"), str(logs),
                        str(dask_out), "--workers", "2"], capture_output=True, text=True, env=env,
                       timeout=300)
    assert p.returncode == 6, p.stderr  # the highest of 3 (unreadable) and 6 (poor)
    files = sorted(str(f) for f in logs.glob("*.csv"))
    code, _, err = run_cli(cli, "batch", *files, "-d", cli_out, "--jobs", 2, check=False)
    assert code == 6, err

    with open(dask_out / "summary.csv") as f:
        dask_rows = {r["file"]: r for r in csv.DictReader(f)}
    with open(cli_out / "summary.csv") as f:
        cli_rows = {r["file"]: r for r in csv.DictReader(f)}
    assert dask_rows.keys() == cli_rows.keys() == set(files)
    for name in files:
        d, c = dask_rows[name], cli_rows[name]
        for k in ("status", "verdict", "refusal"):
            assert d[k] == c[k], (name, k)
        for k in ("hard_iron_x", "hard_iron_y", "hard_iron_z", "field_strength",
                  "residual_std_percent", "coverage_percent"):
            if c[k]:
                assert abs(float(d[k]) - float(c[k])) <= 1e-12 * abs(float(c[k])), (name, k)
            else:
                assert d[k] == "", (name, k)

    unreadable = dask_rows[files[19]]
    assert unreadable["status"] == "unreadable" and "dev19.csv:3:" in unreadable["reason"]
    assert unreadable["reason"] == cli_rows[files[19]]["reason"]
    planar = dask_rows[files[18]]
    assert (planar["status"], planar["verdict"], planar["calibration"]) == ("poor", "poor", "")
    assert planar["reason"].startswith("poor: ") and planar["coverage_percent"] == ""  # offset-2d
    assert not (dask_out / "dev18.json").exists() and not (cli_out / "dev18.json").exists()

    for i in range(DEVICES - 2):
        stem = f"dev{i:02d}"
        got = json.loads((dask_out / f"{stem}.json").read_text())
        assert_same(got, json.loads((cli_out / f"{stem}.json").read_text()))
        truth = json.loads((tmp_path / f"{stem}.truth").read_text())
        field = truth["field_strength"]
        b_err = np.abs(np.array(got["hard_iron"]) - truth["hard_iron"]).max()
        assert b_err < 0.01 * field, (stem, b_err, field)  # 0.5 % noise, 4000 samples
        assert abs(got["field_strength"] - field) < 0.01 * field, stem
        w_err = np.abs(np.array(got["soft_iron"]) - np.array(truth["soft_iron"])).max()
        assert w_err < 0.01, (stem, w_err)
        assert dask_rows[str(logs / f"{stem}.csv")]["status"] == "written"
