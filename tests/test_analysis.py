"""Aggregation, metrics and FD numbers on hand-made data; compare, fd and report end to end."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lift_bench import analysis, measures
from lift_bench.errors import UserError
from lift_bench.models import DEFAULT_MODELS as MODELS  # what a run holds unless --models says

from .conftest import liftbench, liftbench_here


def series(model, edge, rows, length=100.0, lanes=1):
    """rows: (begin, end, sampled_seconds, distance)."""
    df = pd.DataFrame(rows, columns=["begin", "end", "sampled_seconds", "distance"])
    df = df.assign(model=model, edge=edge, length=length, lanes=lanes, entered=1, left=1)
    return measures.with_edie_measures(df)[measures.COLUMNS]


def test_aggregation_sums_time_and_distance():
    # 60 s + a 30 s remainder (horizon 90 s) on a 100 m edge
    s = series("m", "e", [(0, 60, 120.0, 1200.0), (60, 90, 90.0, 300.0)])
    assert list(s["density"]) == pytest.approx([20.0, 30.0])  # veh/km
    agg = measures.aggregate(s, 120)
    (row,) = agg.to_dict("records")
    assert (row["begin"], row["end"]) == (0, 90)
    assert row["sampled_seconds"] == 210.0 and row["distance"] == 1500.0
    assert row["density"] == pytest.approx(210 / (90 * 100) * 1000)  # 23.33, not the mean 25
    assert row["flow"] == pytest.approx(1500 / (90 * 100) * 3600)  # 600 veh/h
    assert row["speed"] == pytest.approx(1500 / 210)  # space-mean, not the mean of 10 and 3.33
    assert row["entered"] == 2 and row["left"] == 2


def test_aggregation_rejects_a_non_multiple():
    s = series("m", "e", [(0, 60, 1.0, 1.0)])
    with pytest.raises(UserError, match="--agg 90: must be a positive multiple of the base period 60 s"):
        measures.aggregate(s, 90)


def density_rows(model, densities, length=100.0, period=300.0):
    return series(model, "e", [(i * period, (i + 1) * period, d * period * length / 1000, 0.0)
                               for i, d in enumerate(densities)], length)


def test_density_metrics_by_hand():
    agg = pd.concat([density_rows("ref", [0, 70, 80, 10]), density_rows("m", [0, 50, 90, 0])])
    metrics = analysis.density_metrics(agg, "ref", threshold=60).set_index("model")
    m = metrics.loc["m"]
    assert m["rmse"] == pytest.approx(math.sqrt((0 + 400 + 100 + 100) / 4))
    assert m["mae"] == pytest.approx(10.0)
    assert m["bias"] == pytest.approx(-5.0)
    assert m["peak"] == pytest.approx(90.0)
    assert (m["onset_min"], m["onset_diff_min"]) == (10.0, 5.0)  # 600 s vs 300 s
    assert (m["dissipation_min"], m["dissipation_diff_min"]) == (15.0, 0.0)
    assert (m["congested_min"], metrics.loc["ref", "congested_min"]) == (5.0, 10.0)
    assert metrics.loc["ref", "rmse"] == 0.0
    assert not m["dissipation_censored"]


def test_congestion_at_the_end_of_the_run_is_a_censored_dissipation():
    agg = pd.concat([density_rows("ref", [0, 70, 80, 10]), density_rows("m", [0, 50, 90, 95])])
    metrics = analysis.density_metrics(agg, "ref", threshold=60).set_index("model")
    assert metrics.loc["m", "dissipation_censored"] and metrics.loc["m", "dissipation_min"] == 20.0
    assert math.isnan(metrics.loc["m", "dissipation_diff_min"])
    assert not metrics.loc["ref", "dissipation_censored"]


def test_density_metrics_without_congestion_and_without_reference():
    agg = pd.concat([density_rows("ref", [0, 70]), density_rows("m", [10, 20])])
    m = analysis.density_metrics(agg, "ref", 60).set_index("model").loc["m"]
    assert np.isnan(m["onset_min"]) and np.isnan(m["onset_diff_min"]) and m["congested_min"] == 0
    with pytest.raises(UserError, match="reference model 'micro' is not in this run"):
        analysis.density_metrics(agg, "micro", 60)


def test_route_travel_times():
    trips = pd.DataFrame({"model": ["a", "a", "a", "a"], "route": ["r", "r", "r", "s"],
                          "duration": [10.0, 20.0, 99.0, 30.0], "finished": [True, True, False, True]})
    rows = {r["route"]: r for r in analysis.route_travel_times(trips).to_dict("records")}
    assert list(rows) == ["r", "s", analysis.ALL_ROUTES]
    assert (rows["r"]["vehicles"], rows["r"]["finished"], rows["r"]["mean_travel_time_s"],
            rows["r"]["unfinished"]) == (3, 2, 15.0, 1)
    everything = rows[analysis.ALL_ROUTES]
    assert (everything["vehicles"], everything["finished"], everything["mean_travel_time_s"],
            everything["unfinished"]) == (4, 3, 20.0, 1)


def test_travel_time_summary_keeps_only_totals_when_routes_are_many():
    trips = pd.DataFrame({"model": "a", "route": [f"r{i}" for i in range(20)], "duration": 10.0, "finished": True})
    travel = analysis.route_travel_times(trips)
    assert len(analysis.travel_time_summary(travel, max_routes=30)) == 21
    (row,) = analysis.travel_time_summary(travel, max_routes=12).to_dict("records")
    assert row["route"] == analysis.ALL_ROUTES and row["finished"] == 20


def test_network_metrics_by_hand():
    # two edges of 1 km, one 60 s interval; ref spends 60 and 120 veh*s, model 60 and 60
    rows = []
    for model, sampled in (("ref", (60.0, 120.0)), ("m", (60.0, 60.0))):
        for edge, s in zip(("e1", "e2"), sampled):
            rows.append({"model": model, "edge": edge, "begin": 0.0, "end": 60.0, "length": 1000.0, "lanes": 1,
                         "sampled_seconds": s, "distance": s * 10.0, "entered": 0, "left": 0})
    agg = measures.with_edie_measures(pd.DataFrame(rows))
    net = analysis.network_metrics(agg, analysis.density_metrics(agg, "ref", 60), "ref").set_index("model")
    # densities: ref 1 and 2 veh/km, m 1 and 1: per-edge RMSE 0 and 1
    assert net.loc["m", "rmse_median"] == pytest.approx(0.5)
    assert net.loc["m", "rmse_max"] == pytest.approx(1.0)
    assert net.loc["m", "rmse_p90"] == pytest.approx(0.9)
    assert net.loc["ref", "vht_h"] == pytest.approx(180 / 3600)
    assert net.loc["m", "vht_diff_pct"] == pytest.approx(-100 / 3)
    assert net.loc["m", "mean_speed_kmh"] == pytest.approx(36.0)
    assert analysis.edges_by_density(agg, ["ref"]) == ["e2", "e1"]


def test_fd_envelope_by_hand():
    fd = analysis.FundamentalDiagram(speed=35.0, lanes=1, effective_length=7.5, tau_f=1.22, tau_j=1.0)
    assert fd.capacity == pytest.approx(3600 / 1.22)  # 2950.8 veh/h
    assert fd.jam_density == pytest.approx(133.333, abs=1e-3)
    # free branch 126 km/h * k, cap 2950.8, congested 27 km/h * (133.33 - k)
    assert fd.flow([10, 23, 100, 140]) == pytest.approx([1260.0, 2898.0, 900.0, 0.0])
    dev = analysis.fd_deviation([10, 20, 23, 100], [1260, 2600, 3200, 0], fd)
    # gaps 0, +80 (under 5 % of capacity = 147.5), +302 (above), -900
    assert dev["share_above"] == pytest.approx(0.25)
    assert dev["mean_excess"] == pytest.approx((0 + 80 + 302 + 0) / 4)
    assert dev["max_excess"] == pytest.approx(302.0)
    assert dev["rmse"] == pytest.approx(math.sqrt((0 + 80**2 + 302**2 + 900**2) / 4))


def test_trapezoidal_fd_when_tau_f_exceeds_the_triangle():
    fd = analysis.FundamentalDiagram(speed=12.5, lanes=1, effective_length=7.5, tau_f=1.67, tau_j=1.0)
    # free 45 km/h * k reaches 2155.7 veh/h at k = 47.9, congested 27 km/h * (133.3 - k) at 53.5:
    # a flat top between them (the triangle's apex would be 1 / 1.6 s = 2250 veh/h)
    assert fd.flow([47, 50, 52, 54]) == pytest.approx([45 * 47, 3600 / 1.67, 3600 / 1.67, 27 * (400 / 3 - 54)])


def test_compare_end_to_end(corridor_run):
    proc = liftbench("compare", str(corridor_run), "--agg", "300")
    assert proc.returncode == 0, proc.stderr
    out = corridor_run / "compare-300s-t60"
    for name in ("density.png", "density.svg", "metrics.csv", "metrics.md", "travel_times.csv", "heatmap.png",
                 "network.csv", "edge_errors.csv"):
        assert (out / name).stat().st_size > 0, name
    metrics = pd.read_csv(out / "metrics.csv")
    assert len(metrics) == len(MODELS) * 6  # models x the corridor's observed edges L1..L6
    assert set(metrics["model"]) == set(MODELS) >= {"micro", "meso", "meso-ltm", "lift", "lwr"}
    assert "rmse" in proc.stdout and "L6" in proc.stdout
    travel = pd.read_csv(out / "travel_times.csv")
    assert set(travel["route"]) == {"main", "minor", analysis.ALL_ROUTES} and (travel["mean_travel_time_s"] > 0).all()
    network = pd.read_csv(out / "network.csv").set_index("model")
    assert (network["edges"] == 8).all()  # L0..L6 and M: every edge, not only the observed ones
    assert network.loc["micro", "rmse_max"] == 0 and network.loc["meso", "rmse_max"] > 0


def test_fd_end_to_end(lanedrop_run):
    proc = liftbench("fd", str(lanedrop_run), "--agg", "60", "--edges", "E1,E2")
    assert proc.returncode == 0, proc.stderr
    out = lanedrop_run / "fd-60s-edges-19073c74"  # the edges chosen are part of the name
    for name in ("fd-overlay.png", "fd-lift.png", "fd-micro.png", "fd-overlay.svg", "fd_metrics.csv"):
        assert (out / name).stat().st_size > 0, name
    metrics = pd.read_csv(out / "fd_metrics.csv")
    assert len(metrics) == len(MODELS) * 2
    assert (metrics["capacity"].round(1) == round(2 * 3600 / 1.22, 1)).all()


def report_on(run, scenario: str, tmp_path):
    """``liftbench report`` on a results root whose latest run of ``scenario`` is ``run``:
    (root, report text). The page is in the run folder; the scenario's index links it."""
    root = tmp_path / "results"
    (root / scenario).mkdir(parents=True)
    os.symlink(run, root / scenario / "latest")
    proc = liftbench("report", scenario, "--out", str(root), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert "run complete" not in proc.stdout  # the run there is reported, none is made
    index = (root / scenario / "report.md").read_text()
    assert "`paper`: [latest/report.md](latest/report.md)" in index, index
    return root, (run / "report.md").read_text()


def test_report_end_to_end(corridor_run, tmp_path):
    """Given as a folder, a run is reported in it and indexed beside it (not under --out,
    where there may be no such scenario); the page shows the tables and every figure it
    links is there."""
    store = tmp_path / "elsewhere" / "corridor"
    store.mkdir(parents=True)
    os.symlink(corridor_run, store / "latest")
    proc = liftbench("report", str(store / "latest"), "--out", str(tmp_path / "results"), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert "run complete" not in proc.stdout  # the run there is reported, none is made
    assert "[latest/report.md](latest/report.md)" in (store / "report.md").read_text()
    assert not (tmp_path / "results").exists()
    text = (corridor_run / "report.md").read_text()
    assert "![density]" in text and "| lift | L1 |" in text and "tau_f" in text and "eclipse-sumo" in text
    assert "wall time (s)" not in text and "liftbench bench" in text
    for link in [line.split("(")[1].rstrip(")") for line in text.splitlines() if line.startswith("![")]:
        assert (corridor_run / link).is_file(), link


@pytest.mark.parametrize(
    "args,message",
    [
        (["--agg", "90"], "--agg 90: must be a positive multiple of the base period 60 s"),
        (["--ref", "warp"], "--ref: reference model 'warp' is not among the compared models"),
        (["--models", "meso,lift"], "the scenario's reference model 'micro' is not among the compared models"),
        (["--edges", "L9"], "--edges: edge 'L9' is not in run"),
    ],
)
def test_compare_bad_input(corridor_run, args, message, capsys):
    proc = liftbench_here(capsys, "compare", str(corridor_run), *args)
    assert proc.returncode == 2
    assert message in proc.stderr and proc.stderr.count("\n") == 1


def test_run_without_reference_model(tmp_path):
    proc = liftbench("run", "corridor", "--models", "meso,lift", "--horizon", "300", "--out", str(tmp_path), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    run = (tmp_path / "corridor" / "latest").resolve()
    proc = liftbench("compare", str(run))
    assert proc.returncode == 2 and "reference model 'micro'" in proc.stderr
    proc = liftbench("compare", str(run), "--ref", "meso")
    assert proc.returncode == 0, proc.stderr
    assert liftbench("fd", str(run)).returncode == 0


def test_missing_run_is_a_clear_error(tmp_path):
    proc = liftbench("compare", str(tmp_path / "nowhere"))
    assert proc.returncode == 2 and f"{tmp_path / 'nowhere'}: no such run folder" in proc.stderr
    assert Path(tmp_path).exists()


def test_lanedrop_is_judged_against_lwr_by_default(lanedrop_run, tmp_path):
    """The lane drop names lwr as its reference: compare and report use it, and the report
    shows micro's table beside it."""
    proc = liftbench("compare", str(lanedrop_run), "--agg", "60")
    assert proc.returncode == 0, proc.stderr
    metrics = pd.read_csv(lanedrop_run / "compare-60s-t60" / "metrics.csv")
    assert set(metrics["reference"]) == {"lwr"}
    assert (metrics[metrics["model"] == "lwr"]["rmse"] == 0).all()
    assert (metrics[metrics["model"] == "micro"]["rmse"] > 0).all()
    _, text = report_on(lanedrop_run, "lanedrop", tmp_path)
    assert "Reference: `lwr`" in text and "(the scenario's reference)" in text
    assert "### The same against micro" in text


def test_a_calibrated_report_keeps_the_paper_report_beside_it(tmp_path):
    """Each report goes into its run's folder; the scenario's index lists the newest of
    each preset, and neither report makes a run when one is there."""
    root = tmp_path / "results"
    for preset in ("paper", "calibrated"):
        proc = liftbench("run", "corridor", "--params", preset, "--models", "lift", "--horizon", "300",
                         "--out", str(root), "--no-progress")
        assert proc.returncode == 0, proc.stderr
    runs = {json.loads(m.read_text())["preset"]: m.parent for m in root.glob("corridor/2*/manifest.json")}
    for preset in ("paper", "calibrated"):
        proc = liftbench("report", "corridor", "--params", preset, "--out", str(root), "--no-progress")
        assert proc.returncode == 0 and "run complete" not in proc.stdout, proc.stderr
    assert set(runs) == {"paper", "corridor-calibrated"}
    for preset, run in runs.items():
        assert f"parameter preset `{preset}`" in (run / "report.md").read_text()
    index = (root / "corridor" / "report.md").read_text()
    assert f"`paper`: [{runs['paper'].name}/report.md]" in index
    assert f"`corridor-calibrated`: [{runs['corridor-calibrated'].name}/report.md]" in index
