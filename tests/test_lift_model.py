"""LIFT on the paper's full 3-hour corridor (LIFT alone is fast enough for a test)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lift_bench import edgedata, measures
from lift_bench.presets import load_preset
from lift_bench.models import BASE_PERIOD, EDGEDATA, lift_model
from lift_bench.scenarios import build, load_scenario


@pytest.fixture(scope="module")
def corridor(tmp_path_factory):
    return build(load_scenario("corridor"), tmp_path_factory.mktemp("b") / "corridor")


def five_minute_density(built, lift_params, folder):
    params = dataclasses.replace(load_preset("paper").for_scenario("corridor"), lift=lift_params)
    lift_model.run(built, params, built.horizon, folder, progress=lambda t: None)
    series = measures.edge_series(
        edgedata.read(folder / EDGEDATA), measures.edge_geometry(built.net), "lift", BASE_PERIOD, built.horizon
    )
    agg = measures.aggregate(series, 300)
    return agg.pivot_table(index="begin", columns="edge", values="density")


def test_step_to_zero_converges(corridor, tmp_path):
    paper = load_preset("paper").for_scenario("corridor").lift
    stepped = five_minute_density(corridor, paper, tmp_path / "dt025")
    exact = five_minute_density(corridor, dataclasses.replace(paper, dt=0.0), tmp_path / "dt0")
    assert stepped["L1"].max() > 80  # the corridor does congest: the comparison is not trivial
    rmse = np.sqrt(((stepped - exact) ** 2).mean())
    assert (rmse <= 5.0).all(), rmse.round(2).to_dict()


def test_lift_conserves_vehicles_on_the_corridor(corridor, tmp_path):
    network, result, _, _ = lift_model.simulate(corridor, load_preset("paper").for_scenario("corridor").lift,
                                                corridor.horizon)
    departed = len(result.departures)
    arrived = sum(a is not None for a in result.arrived)
    assert arrived > 0.95 * departed
    assert max(len(v) for v in result.visits.values()) <= departed
    assert network.links["L4"].predecessors == ("L3", "M")


def test_runs_on_a_netgenerate_grid_like_a_sumo_model(tmp_path):
    """Any SUMO net with a departures table and a route file: here a 3x3 grid, 8 routes."""
    from lift_bench.presets import LiftParams, MesoParams, MicroParams, ModelParams
    from lift_bench.models.lift import Departure

    from .lift_nets import built_scenario, grid_net, grid_routes

    folder = tmp_path / "grid"
    net = grid_net(folder)
    routes = grid_routes(net)
    deps = [Departure(f"v{k}", 2.5 * k, routes[k % len(routes)]) for k in range(200)]
    built = built_scenario(folder, net, deps, 900.0, length=4.5, min_gap=2.0)
    params = ModelParams(micro=MicroParams(), meso=MesoParams(), lift=LiftParams(tau_f=1.8, tau_j=1.0))
    lift_model.run(built, params, 900.0, tmp_path / "out", progress=lambda t: None)
    geometry = measures.edge_geometry(net)
    series = measures.edge_series(edgedata.read(tmp_path / "out" / EDGEDATA), geometry, "lift", BASE_PERIOD, 900.0)
    assert set(series["edge"]) == set(geometry["edge"])
    used = {e for r in routes for e in r}
    busy = series[series["edge"].isin(used)].groupby("edge")["sampled_seconds"].sum()
    assert (busy > 0).all()
    assert series[~series["edge"].isin(used)]["sampled_seconds"].sum() == 0
    trips = (tmp_path / "out" / "tripinfo.xml").read_text().count("<tripinfo ")
    assert trips == 200


def test_edge_sums_built_while_running_equal_those_built_from_kept_visits(corridor):
    """Streaming the measures (no visit kept) changes nothing: per link, stays are added in
    the same FIFO order either way, so the edge sums are bit-equal."""
    from lift_bench.models import BASE_PERIOD
    from lift_bench.models.lift.output import EdgeSums

    p = load_preset("paper").for_scenario("corridor").lift
    network, kept, _, _ = lift_model.simulate(corridor, p, corridor.horizon)
    _, streamed, _, sums = lift_model.simulate(corridor, p, corridor.horizon, period=BASE_PERIOD)
    assert all(not visits for visits in streamed.visits.values())
    after = EdgeSums(network, BASE_PERIOD, corridor.horizon, kept.departures)
    for lid, visits in kept.visits.items():
        for visit in visits:
            if visit.exit is not None:
                after.exited(lid, visit)
        after.close({lid: [v for v in visits if v.exit is None]})
    assert all(np.array_equal(a, b) for a, b in zip(after.rows, sums.rows))
    assert after.reached.tolist() == sums.reached.tolist()
    # a vehicle's sums over its links are added in another order: equal up to rounding
    assert [x for pair in after.per_vehicle for x in pair] == pytest.approx(
        [x for pair in sums.per_vehicle for x in pair], abs=1e-9)
    assert streamed.entered == kept.entered and streamed.arrived == kept.arrived


@pytest.fixture(scope="module")
def busy_grid(tmp_path_factory):
    """A 3x3 grid loaded past its capacity and cut at 240 s, mid-run: vehicles still on
    links, and some entering one at the horizon (their arrival, after the internal lane,
    falls after it; a 46-s cycle has greens across the horizon)."""
    from lift_bench.models.lift import Departure

    from .lift_nets import built_scenario, grid_net, grid_routes

    folder = tmp_path_factory.mktemp("grid")
    net = grid_net(folder, cycle=46)
    routes = grid_routes(net)
    deps = [Departure(f"v{k}", 1.0 * k, routes[k % len(routes)]) for k in range(400)]
    return built_scenario(folder, net, deps, 240.0)


@pytest.mark.parametrize("scenario", ["corridor", "busy_grid"])
@pytest.mark.parametrize("held, chunk", [(65536, 4096), (20, 7), (1, 1)])
def test_edge_sums_in_batches_equal_a_stay_by_stay_reference(request, scenario, held, chunk):
    """The numpy batches of ``lift.trajectory`` give the sums of a plain stay-by-stay pass
    (tests/trajectory_reference.py), whatever the batch size: every link's stays together,
    ``held`` at a time, ``chunk`` per numpy pass."""
    from lift_bench.models.lift.output import EdgeSums

    from .lift_nets import tables_of
    from .trajectory_reference import reference_sums

    built = request.getfixturevalue(scenario)
    p = load_preset("paper").for_scenario("corridor").lift
    network, kept, _, _ = lift_model.simulate(built, p, built.horizon)
    sums_class = type("Sized", (EdgeSums,), {"HELD": held, "HELD_PER_LINK": 0, "CHUNK": chunk})
    sums = sums_class(network, BASE_PERIOD, built.horizon, kept.departures)
    exits = sorted((v.exit_seq, lid, v) for lid, visits in kept.visits.items() for v in visits if v.exit is not None)
    for _, lid, visit in exits:  # in the engine's order, as when streaming
        sums.exited(lid, visit)
    on_links = {lid: [v for v in visits if v.exit is None] for lid, visits in kept.visits.items()}
    sums.close(on_links)
    assert any(on_links.values())
    if scenario == "busy_grid":
        assert any(v.arrive > built.horizon for visits in on_links.values() for v in visits)
    tables, per_vehicle = reference_sums(network, kept.visits, built.horizon, BASE_PERIOD, on_links)
    got_tables = tables_of(sums.rows, sums.links)
    for lid, table in tables.items():
        got = got_tables[lid]
        assert sorted(k for k, row in got.items() if row[0] > 0) == sorted(table)
        for k, row in table.items():
            assert got[k][:3] == pytest.approx(row, rel=1e-9, abs=1e-9), (lid, k)
    for vehicle, pair in per_vehicle.items():
        assert sums.per_vehicle[vehicle].tolist() == pytest.approx(pair, rel=1e-9, abs=1e-9)


def test_rear_on_edge_counts_a_vehicle_on_an_edge_as_sumo_micro_does(tmp_path):
    """SUMO's edgeData counts a vehicle on an edge until its rear has left it; with
    ``rear_on_edge`` LIFT does too (inserted whole, as SUMO's departPos base, and its rear
    its length at its speed behind its front after the stop line), so each edge's sampled
    seconds are micro's; as a point (the default) the first edge is short of micro's by
    5 m / 12.5 m/s."""
    from lift_bench.models.micro import run_micro
    from lift_bench.presets import LiftParams, MicroParams
    from lift_bench.scenarios.routes import read_vehicles, write_departures
    from lift_bench.scenarios.common import BuiltScenario

    from .lift_nets import chain_net

    net = chain_net(tmp_path, [("A", 300.0, 1), ("B", 200.0, 1), ("C", 300.0, 1)])
    name = net.name.removesuffix(".net.xml")
    (tmp_path / f"{name}.rou.xml").write_text(
        '<routes>\n    <vType id="car" length="5" minGap="2.5" speedDev="0" sigma="0"/>\n'
        + "".join(f'    <vehicle id="v{k}" type="car" depart="{60 * k}" departPos="base" departSpeed="max">'
                  '<route edges="A B C"/></vehicle>\n' for k in range(3))
        + "</routes>\n")
    built = BuiltScenario(name, tmp_path, 300.0, 0)
    vehicles, _ = read_vehicles(built.routes)
    write_departures(vehicles, built.departures)

    def sampled(folder, run) -> dict:
        run(folder)
        df = edgedata.read(folder / EDGEDATA)
        return df.groupby("edge")["sampled_seconds"].sum().to_dict()

    micro = sampled(tmp_path / "micro", lambda out: run_micro(built, out, 300.0, MicroParams(), lambda t: None))
    base = LiftParams(tau_f=1.8, tau_j=1.0, dt=0.0, speed_changes=False)
    params = load_preset("paper").for_scenario("corridor")

    def lift(rear: bool):
        p = dataclasses.replace(params, lift=dataclasses.replace(base, rear_on_edge=rear))
        return sampled(tmp_path / f"lift-{rear}", lambda out: lift_model.run(built, p, 300.0, out, lambda t: None))

    with_rear, point = lift(True), lift(False)
    for edge in "AB":
        assert with_rear[edge] == pytest.approx(micro[edge], abs=0.1), (edge, with_rear, micro)
    # the last edge: micro's vehicle leaves at the end of the step its front reached the end in
    assert with_rear["C"] == pytest.approx(micro["C"], abs=3 * 0.25)
    # as points, every edge left at a junction misses the rear's 0.4 s per vehicle
    assert micro["B"] - point["B"] == pytest.approx(3 * 5.0 / 12.5, abs=0.3)


def test_a_rear_longer_than_a_period_is_counted_in_every_period_it_spans():
    """A rear's time after the exit goes to each period it covers (and none past the
    horizon): 50 s + 100 s over 60 s periods is 10 / 60 / 30 s, its length shared alike."""
    from lift_bench.models.lift.output import EdgeSums
    from lift_bench.models.lift.trajectory import DISTANCE, SAMPLED

    class Rows:
        def __init__(self):
            self.added = {}

        def add(self, link, periods, *fields):
            for f, values in fields:
                for k, p, v in zip(link, periods, values):
                    self.added[(int(k), int(p), f)] = self.added.get((int(k), int(p), f), 0.0) + float(v)

    sums = EdgeSums.__new__(EdgeSums)
    sums.period, sums.horizon, sums.vehicle_length, sums._rows = 60.0, 180.0, 5.0, Rows()
    sums._add_rears(np.array([0, 1, 2]), np.array([50.0, 170.0, 200.0]), np.array([100.0, 30.0, 1.0]))
    got = sums._rows.added
    assert [got[(0, p, SAMPLED)] for p in (0, 1, 2)] == pytest.approx([10.0, 60.0, 30.0])
    assert [got[(0, p, DISTANCE)] for p in (0, 1, 2)] == pytest.approx([0.5, 3.0, 1.5])
    assert got[(1, 2, SAMPLED)] == pytest.approx(10.0) and (1, 3, SAMPLED) not in got  # cut at the horizon
    assert not any(k[0] == 2 for k in got)  # an exit after the horizon counts nowhere
