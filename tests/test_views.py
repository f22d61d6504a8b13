"""The time-space diagram: drawn from the edge series it shows, along the route's true
geometry."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import sumolib

from lift_bench import cli
from lift_bench.evaluate import Run
from lift_bench.models.stays import path as stays_path
from lift_bench.models.stays import read as read_stays
from lift_bench.views import timespace as ts


def test_the_main_route_is_the_one_most_vehicles_take(tmp_path):
    path = tmp_path / "departures.csv"
    path.write_text("id,route,depart,depart_lane,type,edges\n"
                    "a,r,0,0,car,A B\nb,r,1,0,car,A B C\nc,r,2,0,car,A B C\nd,r,3,0,car,X\n")
    assert ts.main_route(path) == ("A", "B", "C")


def test_route_geometry_is_edge_lengths_and_junction_lanes(corridor_run):
    run = Run.load(corridor_run)
    route = ts.route_geometry(run.net, ("L1", "L2", "L3"))
    net = sumolib.net.readNet(str(run.net))
    lengths = [net.getEdge(e).getLength() for e in route.edges]
    assert [e - s for s, e in zip(route.starts, route.ends)] == pytest.approx(lengths)
    gaps = [b - a for a, b in zip(route.ends, route.starts[1:])]
    assert all(10 < g < 20 for g in gaps), gaps  # the corridor's 15 m intersections


def test_the_time_space_density_is_the_edge_series_it_was_drawn_from(corridor_run, tmp_path):
    """Every cell of every model's matrix is that model's density on that edge and interval
    in edges.csv (aggregated to the diagram's period), and the figure is written."""
    assert cli.main(["timespace", str(corridor_run), "--agg", "300"]) == 0
    folder = corridor_run / "timespace-300s-L0-L6"
    assert (folder / "timespace.png").stat().st_size > 50_000
    run = Run.load(corridor_run)
    agg = run.aggregated(run.models(None), run.all_edges, 300)
    drawn = pd.read_csv(folder / "timespace.csv")
    route = ts.route_geometry(run.net, ts.main_route(corridor_run / "scenario" / "departures.csv"))
    for model in run.models(None):
        times, matrix = ts.density_matrix(drawn, model, route)
        assert times[0] == 0 and times[-1] == run.manifest["horizon_s"]
        for i, edge in enumerate(route.edges):
            series = agg[(agg["model"] == model) & (agg["edge"] == edge)].sort_values("begin")["density"]
            assert matrix[i] == pytest.approx(series.to_numpy(), abs=1e-3), (model, edge)


def test_a_route_that_is_not_connected_is_refused(corridor_run, capsys):
    assert cli.main(["timespace", str(corridor_run), "--route", "L1,L3"]) == 2
    assert "no connection from L1 to L3" in capsys.readouterr().err


def test_n_curves_are_the_counts_of_edgedata_and_tripinfo(corridor_run):
    """Per model, at vehicle resolution where it has vehicles: D, at every period end, is
    every vehicle that left the edge before it in the model's edgeData (arrived + left), and
    U at the horizon what came onto it (departed + entered; a vehicle on the junction just
    upstream at the horizon is counted in U only). On the entry edge L0, U is the vehicles
    tripinfo shows inserted there; on the last edge L6, D those that arrived. lwr's counts
    are its edgeData's."""
    import csv
    import xml.etree.ElementTree as ET

    from lift_bench.views import ncurves as nc

    assert cli.main(["ncurves", str(corridor_run), "--edges", "L0,L4,L6"]) == 0
    (folder,) = corridor_run.glob("ncurves-edges-*")
    assert (folder / "ncurves.png").stat().st_size > 50_000
    drawn = pd.read_csv(folder / "ncurves.csv")
    with open(corridor_run / "scenario" / "departures.csv", newline="") as fh:
        routes = {row["id"]: row["edges"].split() for row in csv.DictReader(fh)}
    for model in Run.load(corridor_run).models(None):
        curves = drawn[drawn["model"] == model]
        final = curves.groupby("edge").last()
        periods = {}
        for interval in ET.parse(corridor_run / model / "edgedata.xml").iter("interval"):
            for edge in interval.iter("edge"):
                periods.setdefault(edge.get("id"), []).append(
                    (float(interval.get("end")), float(edge.get("departed", 0)) + float(edge.get("entered", 0)),
                     float(edge.get("arrived", 0)) + float(edge.get("left", 0))))
        for edge in ("L0", "L4", "L6"):
            ends, ins, outs = map(np.array, zip(*periods[edge]))
            assert final.loc[edge, "downstream"] == pytest.approx(outs.sum(), abs=1e-6), (model, edge)
            assert -1e-6 <= final.loc[edge, "upstream"] - ins.sum() <= 2, (model, edge)
            if model != "lwr":
                stays = read_stays(stays_path(corridor_run / model))
                left = np.sort(stays.loc[stays["edge"] == edge, "out"].dropna())
                assert list(np.searchsorted(left, ends, side="left")) == list(np.cumsum(outs)), (model, edge)
        trips = list(ET.parse(corridor_run / model / "tripinfo.xml").iter("tripinfo"))
        inserted = sum(float(t.get("depart")) >= 0 and routes[t.get("id")][0] == "L0" for t in trips)
        arrived = sum(float(t.get("arrival")) >= 0 and routes[t.get("id")][-1] == "L6" for t in trips)
        assert final.loc["L0", "upstream"] == pytest.approx(inserted, abs=0.5 if model == "lwr" else 0), model
        assert final.loc["L6", "downstream"] == pytest.approx(arrived, abs=0.5 if model == "lwr" else 0), model
    curve = nc.stay_counts(stays_path(corridor_run / "lift"), ["L4"], Run.load(corridor_run).manifest["horizon_s"])
    queue, _ = nc.largest_queue(curve)
    assert queue == max(curve["upstream"] - curve["downstream"]) and queue >= 1


def test_a_city_routes_axis_names_edges_that_do_not_overlap_and_its_title_fits():
    """A city route (Wildau's: 25 edges, many of 0.2 m) printed every name over the next
    and a title of all its edges wider than the figure: the axis names edges at least
    1 / MAX_LABELS of the route apart, and the title its ends and size."""
    from lift_bench.views.route import Route
    from lift_bench.views.timespace import MAX_LABELS, labelled, route_words

    lengths = [100.0 if k % 3 == 0 else 0.2 for k in range(60)]
    starts, ends, y = [], [], 0.0
    for length in lengths:
        starts.append(y)
        y += length
        ends.append(y)
    route = Route(tuple(f"e{k}" for k in range(60)), tuple(starts), tuple(ends))
    shown = labelled(route)
    middles = [(starts[i] + ends[i]) / 2 for i in shown]
    assert shown[0] == 0 and len(shown) <= MAX_LABELS + 1
    assert min(b - a for a, b in zip(middles, middles[1:])) >= y / MAX_LABELS
    assert route_words(route) == "e0 to e59 (60 edges, 2.01 km)"
    short = Route(("a", "b"), (0.0, 110.0), (100.0, 200.0))
    assert labelled(short) == [0, 1] and route_words(short) == "a b"
