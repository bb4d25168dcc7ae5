"""Shared fixtures of the Python module's tests (tests/python, docs/python.md).

CTest runs them with PYTHONPATH=build/python (the module) and MAGCAL_CLI=build/magcal (the CLI they
are compared with); `python3 -m pytest tests/python` by hand needs the same two variables.
"""
import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
DATA = ROOT / "data"
TESTS = ROOT / "tests"


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: minutes, not seconds (the Dask fleet test)")


@pytest.fixture(scope="session")
def cli():
    exe = os.environ.get("MAGCAL_CLI")
    if not exe or not os.access(exe, os.X_OK):
        pytest.fail("MAGCAL_CLI must name the magcal executable (CTest sets it)")
    return exe


def run_cli(cli, *args, check=True):
    """Runs the CLI; (exit code, stdout, stderr)."""
    p = subprocess.run([cli, *map(str, args)], capture_output=True, text=True)
    if check and p.returncode not in (0, 6):
        raise AssertionError(f"magcal {' '.join(map(str, args))}: exit {p.returncode}\n{p.stderr}")
    return p.returncode, p.stdout, p.stderr


def cli_json(cli, *args):
    return json.loads(run_cli(cli, *args)[1])


def assert_same(a, b, rel=1e-12, path="$"):
    """Equal JSON values: strings, booleans and structure exactly, numbers to `rel` relative."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), f"{path}: keys {a.keys()} != {b.keys()}"
        for k in a:
            assert_same(a[k], b[k], rel, f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{path}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, rel, f"{path}[{i}]")
    elif isinstance(a, bool) or a is None or isinstance(a, str):
        assert a == b, f"{path}: {a!r} != {b!r}"
    else:
        assert isinstance(b, (int, float)) and not isinstance(b, bool), f"{path}: {b!r} not a number"
        assert abs(a - b) <= rel * max(abs(a), abs(b)), f"{path}: {a!r} != {b!r} (rel {rel})"
