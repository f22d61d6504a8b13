"""``liftbench bench``: one scenario, and a sweep of grid sizes with its table, ratios and fit."""

from __future__ import annotations

import csv
import math

import pytest

from lift_bench import bench

from .conftest import liftbench


def test_cost_exponent_recovers_a_power_law():
    events = [1e3, 1e4, 1e5]
    assert bench.cost_exponent(events, [2e-3 * e**1.5 for e in events]) == pytest.approx(1.5)
    assert math.isnan(bench.cost_exponent([10], [1.0]))


def test_single_bench_prints_the_events_and_the_ratio():
    proc = liftbench("bench", "corridor", "--models", "lift,meso-ltm", "--horizon", "300", "--repeat", "1")
    assert proc.returncode == 0, proc.stderr
    assert "vehicle-link events" in proc.stdout and "wall time lift / meso-ltm = " in proc.stdout


def test_size_sweep_writes_table_ratios_exponents_and_figure(tmp_path):
    proc = liftbench("bench", "grid", "--sizes", "2,3", "--vehicles", "400", "--models", "lift,meso-ltm",
                     "--horizon", "600", "--repeat", "1", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    folder = tmp_path / "grid" / "bench"
    rows = list(csv.DictReader(open(folder / "bench.csv")))
    assert [(r["model"], r["size"]) for r in rows] == [("lift", "2"), ("meso-ltm", "2"), ("lift", "3"), ("meso-ltm", "3")]
    # 400 at the grid's own 4x4, scaled with the side: 200 and 300, of which the first 600 s of
    # the profile [1, 2, 3, 3, 2, 1] per 600 s hold a twelfth
    assert [r["vehicles"] for r in rows[::2]] == ["17", "25"]
    assert int(rows[2]["vehicle_link_events"]) > int(rows[0]["vehicle_link_events"]) > 0
    assert all(float(r["wall_s"]) > 0 and float(r["peak_mib"]) > 0 for r in rows)
    ratios = list(csv.DictReader(open(folder / "ratios.csv")))
    assert [r["size"] for r in ratios] == ["2", "3"]
    exponents = {r["model"]: float(r["cost_exponent"]) for r in csv.DictReader(open(folder / "exponents.csv"))}
    assert set(exponents) == {"lift", "meso-ltm"} and all(math.isfinite(v) for v in exponents.values())
    assert (folder / "bench.png").stat().st_size > 0
    assert "cost exponent of lift in vehicle-link events" in proc.stdout


@pytest.mark.parametrize("args,message", [
    (["corridor", "--sizes", "3"], "only a grid has a size"),
    (["grid", "--sizes", "50"], "--sizes: 50 must be in [2, 40]"),
    (["grid", "--sizes", "a,b"], "expected comma-separated integers"),
    (["grid", "--vehicles", "0"], "--vehicles: 0 vehicles"),
])
def test_bad_sweeps_are_user_errors(args, message, tmp_path):
    proc = liftbench("bench", *args, "--models", "lift", "--horizon", "300", "--repeat", "1", "--out", str(tmp_path))
    assert proc.returncode == 2 and message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
