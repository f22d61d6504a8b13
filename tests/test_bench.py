"""``liftbench bench``: one scenario, and a sweep of grid sizes with its table, ratios and fit."""

from __future__ import annotations

import csv
import math

import pytest

from lift_bench import bench
from lift_bench.runner import make_request

from .conftest import liftbench


def test_cost_exponent_recovers_a_power_law():
    events = [1e3, 1e4, 1e5]
    assert bench.cost_exponent(events, [2e-3 * e**1.5 for e in events]) == pytest.approx(1.5)
    assert math.isnan(bench.cost_exponent([10], [1.0]))


def test_single_bench_prints_and_writes_the_events_and_the_ratio(tmp_path):
    """One scenario: the table printed, and the same numbers in bench.csv and ratios.csv
    (the documentation's performance tables are built from them); no fit for one size."""
    proc = liftbench("bench", "corridor", "--models", "lift,meso-ltm", "--horizon", "300", "--repeat", "1",
                     "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert "vehicle-link events" in proc.stdout and "wall time lift / meso-ltm = " in proc.stdout
    folder = tmp_path / "corridor" / "bench"
    rows = list(csv.DictReader(open(folder / "bench.csv")))
    assert [r["model"] for r in rows] == ["lift", "meso-ltm"] and rows[0]["size"] == ""
    printed = {line.split()[0]: float(line.split()[1]) for line in proc.stdout.splitlines()
               if line.split()[:1] in (["lift"], ["meso-ltm"])}
    assert {r["model"]: float(r["wall_s"]) for r in rows} == printed
    (ratio,) = csv.DictReader(open(folder / "ratios.csv"))
    assert f"= {float(ratio['lift_over_meso_ltm']):.2f}" in proc.stdout
    assert not (folder / "exponents.csv").exists()


def test_size_sweep_writes_table_ratios_exponents_and_figure(tmp_path):
    proc = liftbench("bench", "grid", "--sizes", "2,3", "--vehicles", "400", "--models", "lift,meso-ltm",
                     "--horizon", "600", "--repeat", "1", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    folder = tmp_path / "grid" / "bench"
    rows = list(csv.DictReader(open(folder / "bench.csv")))
    assert [(r["model"], r["size"]) for r in rows] == [("lift", "2"), ("meso-ltm", "2"), ("lift", "3"), ("meso-ltm", "3")]
    assert int(rows[2]["vehicle_link_events"]) > int(rows[0]["vehicle_link_events"]) > 0
    assert all(float(r["wall_s"]) > 0 and float(r["peak_mib"]) > 0 for r in rows)
    ratios = list(csv.DictReader(open(folder / "ratios.csv")))
    assert [r["size"] for r in ratios] == ["2", "3"]
    exponents = {r["model"]: float(r["cost_exponent"]) for r in csv.DictReader(open(folder / "exponents.csv"))}
    assert set(exponents) == {"lift", "meso-ltm"} and all(math.isfinite(v) for v in exponents.values())
    assert (folder / "bench.png").stat().st_size > 0
    assert "cost exponent of lift in vehicle-link events" in proc.stdout


def test_a_size_sweep_keeps_the_load_of_the_scenarios_own_size():
    """Vehicle-link events per road edge at 2x2 and 6x6 within 3 % of the 4x4 grid's at 400
    vehicles; a count in proportion to the side is 6 and 9 % off (the walks do not lengthen
    with the side)."""
    request = make_request("grid", ["lift"], 3600.0, None, "paper", "results")
    target = bench.load(bench.resized(request, None, 400))
    for side in (2, 6):
        proportional = bench.resized(request, side, 400)
        kept = bench.at_load(proportional, target)
        assert bench.load(kept) == pytest.approx(target, rel=0.03)
        assert abs(bench.load(kept) - target) < abs(bench.load(proportional) - target)


@pytest.mark.parametrize("args,message", [
    (["corridor", "--sizes", "3"], "only a grid has a size"),
    (["grid", "--sizes", "50"], "--sizes: 50 must be in [2, 40]"),
    (["grid", "--sizes", "a,b"], "expected comma-separated integers"),
    (["grid", "--vehicles", "0"], "--vehicles: 0 vehicles"),
])
def test_bad_sweeps_are_user_errors(args, message, tmp_path):
    proc = liftbench("bench", *args, "--models", "lift", "--horizon", "300", "--repeat", "1", "--out", str(tmp_path))
    assert proc.returncode == 2 and message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
