"""`magcal batch` (the CLI alone): each calibration is what `magcal fit FILE -o` writes, byte for
byte; the summary lists every file; a bad file never stops the others; the exit code."""
import csv
import shutil

import pytest

from conftest import DATA, TESTS, run_cli

BUNDLED = DATA / "qmc5883l-tumble" / "filtered_raw_data.csv"
BROAD32 = TESTS / "data" / "broad" / "32_disturbed_attached_magnet_1cm_dec5.csv"
STATIC = TESTS / "golden" / "static.csv"


def summary(path):
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("jobs", [1, 3])
def test_batch_writes_what_fit_writes(cli, tmp_path, jobs):
    bad = tmp_path / "bad.csv"
    bad.write_text("mx,my,mz\n1,2,3\n1,2,oops\n")
    files = [BUNDLED, STATIC, bad, BROAD32]
    out = tmp_path / "out"
    code, _, err = run_cli(cli, "batch", *files, "-d", out, "--jobs", jobs, "--accept-poor",
                           check=False)
    assert code == 6, err  # the highest of 3 (bad.csv), 4 (static.csv refused), 6 (BROAD32 poor)
    assert "refused (identical)" in err and "bad.csv:3:3" in err
    for f in (BUNDLED, BROAD32):
        fit_out = tmp_path / f"fit_{f.stem}.json"
        run_cli(cli, "fit", f, "-q", "--accept-poor", "-o", fit_out)
        assert (out / f"{f.stem}.json").read_bytes() == fit_out.read_bytes()
    rows = summary(out / "summary.csv")
    assert [r["file"] for r in rows] == [str(f) for f in files]
    assert [r["status"] for r in rows] == ["written", "refused", "unreadable", "written"]
    assert rows[3]["verdict"] == "poor" and rows[3]["reason"].startswith("poor: ")
    assert rows[0]["verdict"] == "acceptable" and rows[0]["calibration"] == str(out / f"{BUNDLED.stem}.json")
    # The bundled recording's b and F as the README states them.
    assert float(rows[0]["hard_iron_x"]) == pytest.approx(6194.2249, abs=1e-4)
    assert float(rows[0]["field_strength"]) == pytest.approx(1069.9245, abs=1e-4)
    assert float(rows[0]["coverage_percent"]) == 100.0
    assert rows[1]["refusal"] == "identical" and rows[1]["reason"].startswith("the samples are all")
    assert rows[2]["reason"].startswith(f"{bad}:3:3: found 'oops'")
    assert not (out / "static.json").exists() and not (out / "bad.json").exists()


def test_batch_exit_codes_and_usage(cli, tmp_path):
    out = tmp_path / "out"
    assert run_cli(cli, "batch", BUNDLED, "-d", out, "-q")[0] == 0
    assert sorted(p.name for p in out.iterdir()) == ["filtered_raw_data.json", "summary.csv"]
    # Two inputs that would be written to one file: a usage error before anything is read.
    other = tmp_path / "x" / BUNDLED.name
    other.parent.mkdir()
    shutil.copy(BUNDLED, other)
    code, _, err = run_cli(cli, "batch", BUNDLED, other, "-d", tmp_path / "o2", check=False)
    assert code == 2 and "would both be written to" in err
    code, _, err = run_cli(cli, "batch", BUNDLED, "-d", tmp_path / "o3", "-m", "nope", check=False)
    assert code == 2
    # A poor verdict: exit 6 and not written, unless --accept-poor (still 6).
    code, _, _ = run_cli(cli, "batch", BROAD32, "-d", tmp_path / "o4", check=False)
    assert code == 6 and summary(tmp_path / "o4" / "summary.csv")[0]["status"] == "poor"
    assert not (tmp_path / "o4" / f"{BROAD32.stem}.json").exists()
    # Refused: exit 4.
    assert run_cli(cli, "batch", STATIC, "-d", tmp_path / "o5", check=False)[0] == 4
