"""The Python module against the CLI on the same files, against simulated truths, and on bad input.

Every comparison with the CLI is to 1e-12 relative (tests/python/conftest.py: assert_same); the
module uses the CLI's task count (tasks=0: one per hardware thread), so the ml sums are split as
the CLI splits them.
"""
import json
import math

import numpy as np
import pytest

import magcal
from conftest import DATA, TESTS, assert_same, cli_json, run_cli

BUNDLED = DATA / "qmc5883l-tumble" / "filtered_raw_data.csv"
BROAD01 = TESTS / "data" / "broad" / "01_undisturbed_slow_rotation_A_dec5.csv"
BROAD32 = TESTS / "data" / "broad" / "32_disturbed_attached_magnet_1cm_dec5.csv"
PLANAR = TESTS / "golden" / "planar_turn.csv"
STATIC = TESTS / "golden" / "static.csv"


def python_record(path, **options):
    d = magcal.read(str(path))
    r = magcal.fit(d["mag"], name=str(path), columns=d["columns"], **options)
    return r, json.loads(r.to_json())


@pytest.mark.parametrize(
    "path, options, flags",
    [
        (BUNDLED, {}, []),
        (BUNDLED, {"method": "ellipsoid"}, ["--method", "ellipsoid"]),
        (BUNDLED, {"method": "minmax"}, ["--method", "minmax"]),
        (BUNDLED, {"method": "sphere-newton"}, ["--method", "sphere-newton"]),
        (BUNDLED, {"model": "diagonal", "field_strength": 50.0}, ["--model", "diagonal", "-F", "50"]),
        (BROAD32, {}, []),  # disturbed: the robust loss rejects samples
        (BROAD32, {"robust": "huber", "model": "full"}, ["--robust", "huber", "--model", "full"]),
        (PLANAR, {}, []),  # planar: falls back to offset-2d
        (BROAD01, {"dip": 64.0}, ["--dip", "64"]),
    ],
)
def test_fit_equals_cli_json(cli, path, options, flags):
    result, record = python_record(path, **options)
    expected = cli_json(cli, "fit", path, "--json", "-q", *flags)
    assert_same(record, expected)
    assert result.quality == expected["quality"]
    assert result.verdict == expected["quality"]["verdict"]["rating"]
    np.testing.assert_array_equal(result.hard_iron, expected["hard_iron"])
    np.testing.assert_array_equal(result.soft_iron, expected["soft_iron"])
    assert result.field_strength == expected["field_strength"]


def test_split_passes_equal_cli(cli, tmp_path):
    # 40,000 samples: each ml pass is split into chunks of at least 16,384 (two or more tasks on
    # a machine with two or more cores), as the CLI splits it.
    csv = tmp_path / "sim.csv"
    run_cli(cli, "simulate", "-o", csv, "--samples", 40000, "--seed", 7, "--outliers-percent", 3)
    _, record = python_record(csv)
    assert_same(record, cli_json(cli, "fit", csv, "--json", "-q"))


def test_fit_recovers_simulated_truth():
    sim = magcal.simulate(samples=5000, seed=3, noise_percent=0.5, field_strength=48.0)
    r = magcal.fit(sim["mag"], field_strength=48.0)
    truth = sim["truth"]
    assert np.abs(r.hard_iron - truth.hard_iron).max() < 0.01 * 48.0
    w_true = truth.soft_iron * 48.0 / truth.field_strength
    assert np.abs(r.soft_iron - w_true).max() < 0.01 * np.abs(w_true).max()
    assert r.verdict == "good"
    calibrated = r.apply(sim["mag"])
    assert abs(np.linalg.norm(calibrated, axis=1).mean() - 48.0) < 0.05


def test_any_float_dtype_and_order():
    sim = magcal.simulate(samples=2000, seed=4)
    m32 = sim["mag"].astype(np.float32)
    ref = magcal.fit(m32.astype(np.float64))
    for variant in (m32, np.asfortranarray(m32), m32.astype(np.longdouble)):
        r = magcal.fit(variant)
        np.testing.assert_array_equal(r.hard_iron, ref.hard_iron)
        np.testing.assert_array_equal(r.soft_iron, ref.soft_iron)
    # A non-contiguous view (every other row of a wider array) reads the same values.
    wide = np.zeros((2000, 6))
    wide[:, ::2] = sim["mag"]
    np.testing.assert_array_equal(magcal.fit(wide[:, ::2]).hard_iron, magcal.fit(sim["mag"]).hard_iron)


def test_refusals_raise_with_the_cli_reason(cli, tmp_path):
    # A device that was hardly turned (the golden static file), and samples along a line.
    t = np.linspace(-1, 1, 200)[:, None]
    line = np.hstack([t, 2 * t, 3 * t]) * 40 + 5 + np.random.default_rng(1).normal(0, 0.05, (200, 3))
    line_csv = tmp_path / "line.csv"
    np.savetxt(line_csv, line, delimiter=",", header="mx,my,mz", comments="")
    for path, kind in ((STATIC, "identical"), (line_csv, "degenerate")):
        code, _, err = run_cli(cli, "fit", path, check=False)
        assert code == 4
        with pytest.raises(magcal.Refused) as e:
            magcal.fit(magcal.read(str(path))["mag"])
        assert e.value.kind == kind and f"refused ({kind}): {path}: {e.value.reason}" in err
        assert str(e.value) == f"refused ({kind}): {e.value.reason}"


def test_bad_arrays_raise_value_error_naming_the_row():
    good = magcal.simulate(samples=100, seed=5)["mag"]
    with pytest.raises(ValueError, match=r"shape \(100, 2\)"):
        magcal.fit(good[:, :2])
    with pytest.raises(ValueError, match=r"shape \(300,\)"):
        magcal.fit(good.ravel())
    bad = good.copy()
    bad[42, 1] = np.nan
    with pytest.raises(ValueError, match=r"row 42 \(0-based\) is not finite"):
        magcal.fit(bad)
    bad[42, 1] = np.inf
    with pytest.raises(ValueError, match=r"row 42"):
        magcal.Calibration.from_json(magcal.fit(good).to_json()).apply(bad)
    with pytest.raises(ValueError, match=r"5 rows; a fit needs at least 10"):
        magcal.fit(good[:5])
    with pytest.raises(ValueError, match="method 'ml2'"):
        magcal.fit(good, method="ml2")
    with pytest.raises(ValueError, match="needs"):
        magcal.fit(good, method="sphere-newton", fix_radius=True)  # no field_strength
    with pytest.raises(ValueError):
        magcal.fit([["a", "b", "c"]] * 20)


def test_calibration_json_round_trip_and_apply(cli, tmp_path):
    cal_path = tmp_path / "cal.json"
    run_cli(cli, "fit", BUNDLED, "-q", "-o", cal_path)
    cal = magcal.Calibration.from_json(str(cal_path))
    assert cal.to_json() + "\n" == cal_path.read_text()
    again = magcal.Calibration.from_json(cal.to_json())
    np.testing.assert_array_equal(again.soft_iron, cal.soft_iron)
    mag = magcal.read(str(BUNDLED))["mag"]
    expected = (mag - cal.hard_iron) @ cal.soft_iron.T
    np.testing.assert_allclose(cal.apply(mag), expected, rtol=1e-13, atol=1e-10)
    # The CLI's apply prints 9 significant digits.
    _, out, _ = run_cli(cli, "apply", "-c", cal_path, BUNDLED)
    cli_rows = np.loadtxt(out.splitlines()[1:], delimiter=",")
    np.testing.assert_allclose(cal.apply(mag), cli_rows[:, :3], rtol=1e-8)
    saved = tmp_path / "again.json"
    again.save(str(saved))
    assert saved.read_text() == cal_path.read_text()
    with pytest.raises(magcal.InputError, match="soft_iron"):
        magcal.Calibration.from_json(str(TESTS / "bad_input" / "cal_not_positive_definite.json"))


def test_heading_equals_cli(cli, tmp_path):
    cal_path = tmp_path / "cal.json"
    run_cli(cli, "fit", BROAD01, "-q", "--accept-poor", "-o", cal_path)
    # --filter none: the per-sample compass magcal.heading computes (BROAD01 has a gyroscope, so
    # the CLI's default would be the orientation filter).
    _, out, _ = run_cli(cli, "heading", "-c", cal_path, BROAD01, "--declination", "4.5",
                        "--filter", "none")
    lines = out.splitlines()
    assert lines[0] == "heading_deg,pitch_deg,roll_deg,dip_deg,true_heading_deg,reliable"
    rows = np.loadtxt(lines[1:], delimiter=",")
    d = magcal.read(str(BROAD01))
    h = magcal.heading(d["mag"], d["accel"], magcal.Calibration.from_json(cal_path), declination=4.5)
    for i, key in enumerate(["heading_deg", "pitch_deg", "roll_deg", "dip_deg", "true_heading_deg"]):
        diff = np.abs(h[key] - rows[:, i])
        if key.endswith("heading_deg"):
            diff = np.minimum(diff, 360 - diff)
        assert diff.max() <= 0.0005 + 1e-9, key  # the CLI prints 3 decimals
    np.testing.assert_array_equal(h["reliable"], rows[:, 5].astype(bool))


def test_heading_against_simulated_attitude():
    # Noise-free: the truth calibration and the specific force give the truth attitude.
    sim = magcal.simulate(samples=500, seed=6, motion="cap", cap_deg=40, noise_percent=0,
                          accel_noise=0)
    h = magcal.heading(sim["mag"], sim["accel"], sim["truth"], declination=-10.0)
    diff = np.abs(h["heading_deg"] - sim["heading_deg"])
    assert np.minimum(diff, 360 - diff).max() < 1e-9
    np.testing.assert_allclose(h["pitch_deg"], sim["pitch_deg"], atol=1e-9)
    np.testing.assert_allclose(h["roll_deg"], sim["roll_deg"], atol=1e-9)
    np.testing.assert_allclose(h["dip_deg"], 60, atol=1e-9)
    diff = np.abs(h["true_heading_deg"] - (sim["heading_deg"] - 10.0) % 360)
    assert np.minimum(diff, 360 - diff).max() < 1e-9
    assert h["reliable"].all()


def test_field_equals_cli_and_wmm_test_value(cli):
    expected = cli_json(cli, "field", "--location", "47.37,8.54,0.4", "--date", "2026-06-01",
                        "--json")["field"]
    f = magcal.field(47.37, 8.54, 0.4, "2026-06-01")
    for k in ("x_nt", "y_nt", "z_nt", "f_nt", "declination_deg", "inclination_deg"):
        assert math.isclose(f[k], expected[k], rel_tol=1e-12), k
    import datetime

    by_date = magcal.field(47.37, 8.54, 0.4, datetime.date(2026, 6, 1))
    assert by_date["f_nt"] == f["f_nt"] and math.isnan(f["grid_variation_deg"])  # below 55 deg
    # The WMM2025 report's first test value (tests/data/geomag/WMM2025_TEST_VALUE_TABLE_FOR_REPORT.txt):
    # 2025.0, 0 km, 80 N, 0 E: X 6521.6, Y 145.9, Z 54791.5, F 55178.5 nT, I 83.21, D 1.28 deg.
    r = magcal.field(80, 0, 0, 2025.0)
    for k, v in {"x_nt": 6521.6, "y_nt": 145.9, "z_nt": 54791.5, "f_nt": 55178.5}.items():
        assert abs(r[k] - v) <= 0.05 + 1e-9, k
    assert abs(r["inclination_deg"] - 83.21) <= 0.005 and abs(r["declination_deg"] - 1.28) <= 0.005
    with pytest.raises(ValueError, match="date"):
        magcal.field(0, 0, 0, "yesterday")


def test_simulate_equals_cli(cli, tmp_path):
    csv, truth = tmp_path / "s.csv", tmp_path / "t.json"
    run_cli(cli, "simulate", "-o", csv, "--truth", truth, "--samples", 300, "--seed", 11,
            "--motion", "figure8", "--outliers-percent", 5)
    sim = magcal.simulate(samples=300, seed=11, motion="figure8", outliers_percent=5)
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(sim["mag"], table[:, 0:3])
    np.testing.assert_array_equal(sim["accel"], table[:, 3:6])
    np.testing.assert_array_equal(sim["outlier"], table[:, 9].astype(bool))
    assert sim["truth"].to_json() == truth.read_text()


def test_read_reports_columns():
    d = magcal.read(str(BROAD01))
    assert d["mag"].shape[1] == 3 and d["accel"].shape == d["mag"].shape
    assert d["format"] == "csv" and d["units"] is None
    assert d["lines"][0] >= 1 and np.all(np.diff(d["lines"]) > 0)
    with pytest.raises(magcal.InputError, match=r"not_numeric|non_numeric|line \d+"):
        magcal.read(str(TESTS / "bad_input" / "non_numeric.csv"))


def test_threads_fit_at_once():
    # fit releases the GIL: four Python threads fit four arrays at once, each with the result it
    # gets alone.
    from concurrent.futures import ThreadPoolExecutor

    mags = [magcal.simulate(samples=3000, seed=20 + i)["mag"] for i in range(4)]
    alone = [magcal.fit(m).hard_iron for m in mags]
    with ThreadPoolExecutor(4) as pool:
        together = list(pool.map(lambda m: magcal.fit(m).hard_iron, mags))
    for a, t in zip(alone, together):
        np.testing.assert_array_equal(a, t)


# Logs read through the one dispatch (magcal/io/read_input.hpp), as the CLI reads them.
ULOG_SMALL = TESTS / "data" / "px4" / "sample_log_small_mag.ulg"
ULOG_FLIGHT = TESTS / "data" / "px4" / "sample_sensor_combined.ulg"
DATAFLASH = TESTS / "data" / "dataflash" / "flightdata_pilot_0004.BIN"


def test_read_ulog_equals_pyulog_csv():
    # vehicle_magnetometer of the bench log against pyulog's CSV export of the same topic (6
    # significant digits there): the values, their count and what the reader says of them.
    d = magcal.read(str(ULOG_SMALL), topic="vehicle_magnetometer")
    assert d["format"] == "ulog" and d["units"] == "gauss" and d["frame"] == "px4-body"
    assert d["source"] == "vehicle_magnetometer[0]"
    assert any("after applying its stored calibration" in w for w in d["warnings"]), d["warnings"]
    csv = np.loadtxt(TESTS / "data" / "px4" / "sample_log_small_vehicle_magnetometer.csv",
                     delimiter=",", skiprows=1)
    assert d["mag"].shape == (len(csv), 3)
    np.testing.assert_allclose(d["mag"], csv[:, 1:4], rtol=0, atol=5e-6)
    with pytest.raises(magcal.InputError, match="2 instances of topic 'sensor_mag' and none chosen"):
        magcal.read(str(ULOG_SMALL))  # several magnetometer series and none chosen
    raw = magcal.read(str(ULOG_SMALL), topic="sensor_mag", instance=1)
    assert raw["frame"] == "sensor" and raw["source"] == "sensor_mag[1]" and len(raw["mag"]) == 6


def test_ulog_fit_refused_as_the_cli_refuses(cli):
    # The PX4 sample flight (sensor_combined, level): refused as planar by both, for one reason.
    d = magcal.read(str(ULOG_FLIGHT))
    assert d["format"] == "ulog" and d["units"] == "gauss"
    code, _, err = run_cli(cli, "fit", ULOG_FLIGHT, "-q", check=False)
    assert code == 4
    with pytest.raises(magcal.Refused) as e:
        magcal.fit(d["mag"], name=str(ULOG_FLIGHT), columns=d["columns"])
    assert f"refused ({e.value.kind})" in err
    assert e.value.reason.split(":")[0] in err


def test_dataflash_fit_equals_cli_json(cli):
    # The flight log (its verdict is poor: the CLI prints it all the same): the record, units
    # ("mG") and frame ("ardupilot-body") included, equal to the CLI's to 1e-12.
    d = magcal.read(str(DATAFLASH))
    assert d["format"] == "dataflash" and d["units"] == "mG" and d["frame"] == "ardupilot-body"
    assert d["source"] == "MAG[0]" and d["accel"] is None
    r = magcal.fit(d["mag"], name=str(DATAFLASH), columns=d["columns"], units=d["units"],
                   frame=d["frame"])
    record = json.loads(r.to_json())
    expected = cli_json(cli, "fit", DATAFLASH, "--json", "-q")
    assert expected["units"] == "mG" and expected["frame"] == "ardupilot-body"
    assert_same(record, expected)
    # As logged (ArduPilot's calibration kept), it is another field: the option reaches the reader.
    kept = magcal.read(str(DATAFLASH), autopilot_corrected=True)
    assert kept["mag"].shape == d["mag"].shape
    assert np.max(np.abs(kept["mag"] - d["mag"])) > 100  # mG: the old offsets are hundreds
