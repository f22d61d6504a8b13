"""Shared fixtures: real SUMO runs on shortened horizons, done once per test session."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def liftbench(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run the real CLI in a subprocess (worker processes and exit codes as a user sees them)."""
    return subprocess.run(
        [sys.executable, "-m", "lift_bench", *args], capture_output=True, text=True, cwd=cwd or ROOT
    )


@pytest.fixture(scope="session")
def corridor_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("results")
    proc = liftbench("run", "corridor", "--horizon", "900", "--out", str(out), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    return (out / "corridor" / "latest").resolve()


@pytest.fixture(scope="session")
def lanedrop_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("results")
    proc = liftbench("run", "lanedrop", "--horizon", "900", "--out", str(out), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    return (out / "lanedrop" / "latest").resolve()
