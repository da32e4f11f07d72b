"""Shared helpers of the Python tests: the repository, the `sinew` program, the shared data."""

import os
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "data"


def sinew_bin() -> str:
    """The `sinew` program to compare against: $SINEW_BIN, else the workspace's build."""
    env = os.environ.get("SINEW_BIN")
    if env:
        return env
    for profile in ("release", "debug"):
        p = ROOT / "target" / profile / "sinew"
        if p.exists():
            return str(p)
    found = shutil.which("sinew")
    if found:
        return found
    pytest.skip("SKIPPED: no sinew program (cargo build --release, or set SINEW_BIN)")


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sinew_bin(), *args], capture_output=True, text=True)


def require_shared() -> pathlib.Path:
    """../shared/data, or a skip with a printed SKIPPED line (a failure when CI is set)."""
    if SHARED.is_dir():
        return SHARED
    if os.environ.get("CI"):
        pytest.fail(f"CI is set but {SHARED} is missing")
    print(f"SKIPPED: {SHARED} is absent")
    pytest.skip(f"{SHARED} is absent")


def strip_times(value):
    """A report without its wall-clock figures (`seconds`), which differ run to run."""
    if isinstance(value, dict):
        return {k: strip_times(v) for k, v in value.items() if k != "seconds"}
    if isinstance(value, list):
        return [strip_times(v) for v in value]
    return value
