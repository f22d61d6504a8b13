"""Vehicle trajectories on the time-space diagram: LIFT's are the motion its edge data
measures, micro's are its FCD positions along the route."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from lift_bench import cli
from lift_bench.evaluate import Run
from lift_bench.models import stays
from lift_bench.views import timespace as ts
from lift_bench.views.trajectories import fcd_paths, lift_paths

from .conftest import ROOT, liftbench


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory) -> Path:
    """Micro with FCD and LIFT in continuous time (dt = 0: its stays hold the exact times
    its edge measures integrate), 15 minutes of the corridor."""
    folder = tmp_path_factory.mktemp("trajectories")
    preset = yaml.safe_load((ROOT / "configs" / "paper.yaml").read_text())
    preset["corridor"]["lift"]["dt"] = 0.0
    (folder / "exact.yaml").write_text(yaml.safe_dump(preset))
    proc = liftbench("run", "corridor", "--models", "micro,lift", "--horizon", "900", "--trajectories",
                     "--params", str(folder / "exact.yaml"), "--out", str(folder), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    return (folder / "corridor" / "latest").resolve()


def _route(run: Run) -> ts.Route:
    return ts.route_geometry(run.net, ts.main_route(run.folder / "scenario" / "departures.csv"))


def _edge_distance(paths, route: ts.Route, period: float) -> dict:
    """(edge, period index) -> metres driven on it, from the paths' steps within the edge."""
    out: dict = {}
    for path in paths:
        t, y = path[:, 0], path[:, 1]
        for i, edge in enumerate(route.edges):
            inside = (y[:-1] >= route.starts[i] - 1e-9) & (y[1:] <= route.ends[i] + 1e-9)
            for t0, dy in zip(t[:-1][inside], np.diff(y)[inside]):
                key = (edge, int(t0 // period))
                out[key] = out.get(key, 0.0) + dy
    return out


def test_lift_trajectories_drive_the_distance_of_its_edge_data(recorded_run):
    """Per route edge and minute, the metres LIFT's drawn vehicles move equal speed x
    sampledSeconds of its edgeData: the paths are the trajectory its measures integrate."""
    run = Run.load(recorded_run)
    route = _route(run)
    paths = lift_paths(stays.path(recorded_run / "lift"), run.net, run.manifest["effective_length"], route, 900.0)
    drawn = _edge_distance(paths, route, 60.0)
    checked = 0
    rows = pq.read_table(recorded_run / "lift" / "edgedata.parquet").to_pandas()
    for edge, begin, sampled, speed in zip(rows["edge_id"].astype(str), rows["interval_begin"],
                                           rows["edge_sampledSeconds"], rows["edge_speed"]):
        if edge in route.edges and sampled > 0:
            k = int(begin // 60)
            assert drawn.get((edge, k), 0.0) == pytest.approx(speed * sampled, rel=2e-3, abs=1.0), (edge, k)
            checked += 1
    assert checked > 50
    assert all(np.all(np.diff(p[:, 0]) >= 0) and np.all(np.diff(p[:, 1]) >= -1e-9) for p in paths)


def test_micro_trajectories_are_its_fcd_positions_along_the_route(recorded_run):
    run = Run.load(recorded_run)
    route = _route(run)
    paths = fcd_paths(recorded_run / "micro" / "fcd.xml", route)
    assert len(paths) > 50
    # the first vehicle on the route's first edge: its path's points there are its FCD samples
    first = route.edges[0]
    samples = []
    vehicle = None
    for step in ET.parse(recorded_run / "micro" / "fcd.xml").iter("timestep"):
        for v in step.iter("vehicle"):
            if vehicle is None and v.get("lane").rsplit("_", 1)[0] == first:
                vehicle = v.get("id")
            if v.get("id") == vehicle and v.get("lane").rsplit("_", 1)[0] == first:
                samples.append((float(step.get("time")), float(v.get("pos"))))
    path = min(paths, key=lambda p: p[0, 0])
    on_first = path[path[:, 1] <= route.ends[0]]
    np.testing.assert_allclose(on_first, np.array(samples), atol=1e-9)
    assert all(np.all(np.diff(p[:, 0]) > 0) and np.all(np.diff(p[:, 1]) >= -1e-6) for p in paths)


def test_trajectories_are_drawn_and_a_run_without_fcd_says_so(recorded_run, corridor_run, capsys):
    assert cli.main(["timespace", str(recorded_run), "--trajectories"]) == 0
    assert (recorded_run / "timespace-60s-L0-L6-trajectories" / "timespace.png").stat().st_size > 50_000
    assert "note:" not in capsys.readouterr().err
    assert cli.main(["timespace", str(corridor_run), "--trajectories", "--models", "micro,lift"]) == 0
    err = capsys.readouterr().err
    assert "micro: run" in err and "--trajectories" in err and len(err.strip().splitlines()) == 1
