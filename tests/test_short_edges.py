"""Edges shorter than one vehicle, as OpenStreetMap imports have them: merged into a link with
their plain neighbours, or, between junctions with a choice, holding one vehicle per lane;
either way capacity is the narrowest part's lanes / tau_f, and the measures of a merged
link are split back onto every SUMO edge of it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lift_bench.evaluate import Run
from lift_bench.models.lift import Departure, Engine
from lift_bench.models.lift.output import EdgeSums, per_edge
from lift_bench.models.lwr import LwrEngine
from lift_bench.scenarios.common import element, netconvert, write_xml

from .conftest import ROOT, liftbench
from .lift_nets import L_EFF, chain_net, lift_network, tables_of

WINDOW = (300.0, 900.0)  # steady, after the queue upstream has formed
TAU_J = 1.0


def short_net(folder: Path) -> Path:
    """A 5 m edge between two 100 m edges: shorter than one vehicle."""
    folder.mkdir(parents=True, exist_ok=True)
    xs = {"a": 0.0, "b": 100.0, "c": 105.0, "d": 205.0}
    write_xml(folder / "s.nod.xml", "nodes", [element("node", id=n, x=x, y=0.0) for n, x in xs.items()])
    write_xml(folder / "s.edg.xml", "edges", [
        element("edge", id=e, from_=f, to=t, numLanes=1, speed=13.9)
        for e, f, t in (("AB", "a", "b"), ("BC", "b", "c"), ("CD", "c", "d"))
    ])
    return netconvert(folder, "s", {"node-files": "s.nod.xml", "edge-files": "s.edg.xml"})


def stub_net(folder: Path, length: float, lanes: int, signal: bool = False) -> Path:
    """Two approaches P1, P2 into a short edge X (a stub between the two junctions of a
    cluster), which leads to two exits S1, S2: X has a choice at both ends; with ``signal``
    its end is a traffic light."""
    folder.mkdir(parents=True, exist_ok=True)
    nodes = {"p1": (-300.0, 60.0), "p2": (-300.0, -60.0), "j1": (0.0, 0.0), "j2": (length, 0.0),
             "s1": (length + 300.0, 60.0), "s2": (length + 300.0, -60.0)}
    write_xml(folder / "c.nod.xml", "nodes", [
        element("node", id=n, x=x, y=y, type="traffic_light" if signal and n == "j2" else "priority")
        for n, (x, y) in nodes.items()])
    edges = [("P1", "p1", "j1", 3), ("P2", "p2", "j1", 3), ("X", "j1", "j2", lanes), ("S1", "j2", "s1", 3),
             ("S2", "j2", "s2", 3)]
    write_xml(folder / "c.edg.xml", "edges", [element("edge", id=e, from_=f, to=t, numLanes=n, speed=13.9)
                                               for e, f, t, n in edges])
    return netconvert(folder, "c", {"node-files": "c.nod.xml", "edge-files": "c.edg.xml"})


def passed(times, window=WINDOW) -> int:
    return sum(1 for t in times if t is not None and window[0] <= t < window[1])


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    shorts=st.lists(st.tuples(st.floats(0.3, 7.4), st.integers(1, 3)), min_size=1, max_size=4),
    lanes=st.integers(1, 3),
    tau_f=st.floats(L_EFF / 13.9 + TAU_J, 2.2),
    dt=st.sampled_from([0.0, 0.25]),
)
def test_a_chain_of_short_edges_passes_its_narrowest_lanes_over_tau_f(tmp_path_factory, shorts, lanes, tau_f, dt):
    """A feeder A, a chain of edges shorter than one vehicle, an exit B: LIFT merges the
    chain (with a neighbour, until it is one vehicle long) and passes min(lanes) / tau_f,
    as lwr does; every SUMO edge of it is in the merged link."""
    edges = [("A", 400.0, lanes)] + [(f"X{i}", round(length, 2), n) for i, (length, n) in enumerate(shorts)]
    edges.append(("B", 200.0, lanes))
    network = lift_network(chain_net(tmp_path_factory.mktemp("chain"), edges, speed=13.9), TAU_J, tau_f=tau_f)
    assert sorted(network.edge_link) == sorted(e for e, _, _ in edges)
    assert network.merged and not network.one_vehicle
    narrowest = min(n for _, _, n in edges)
    route = network.link_route(tuple(e for e, _, _ in edges))
    deps = [Departure(f"v{k}", 0.0, route) for k in range(int(WINDOW[1] * narrowest / tau_f) + 60)]
    result = Engine(network, deps, tau_f, 1.0, dt).run(WINDOW[1] + 10)
    expected = (WINDOW[1] - WINDOW[0]) * narrowest / tau_f
    assert abs(passed(result.arrived) - expected) <= (WINDOW[1] - WINDOW[0]) / 100, (passed(result.arrived), expected)
    fluid = LwrEngine(network, deps, tau_f, 0.5, WINDOW[1] + 10).run()
    assert abs(passed(fluid.arrived) - expected) <= (WINDOW[1] - WINDOW[0]) / 100 + 1


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(length=st.floats(0.3, 7.4), lanes=st.integers(1, 2), tau_f=st.floats(L_EFF / 13.9 + TAU_J, 2.2),
       dt=st.sampled_from([0.0, 0.25]))
def test_a_stub_between_two_junctions_passes_its_lanes_over_tau_f(tmp_path_factory, length, lanes, tau_f, dt):
    """A stub X with two ways in and two out holds one vehicle per lane and passes lanes /
    tau_f, fed from both approaches to both exits (LIFT and lwr)."""
    network = lift_network(stub_net(tmp_path_factory.mktemp("stub"), round(length, 2), lanes), TAU_J, tau_f=tau_f)
    assert network.one_vehicle == ("X",) and network.links["X"].storage >= lanes
    routes = [("P1", "X", "S1"), ("P2", "X", "S2"), ("P1", "X", "S2"), ("P2", "X", "S1")]
    deps = [Departure(f"v{k}", 0.0, routes[k % 4]) for k in range(int(WINDOW[1] * lanes / tau_f) + 80)]
    expected = (WINDOW[1] - WINDOW[0]) * lanes / tau_f
    result = Engine(network, deps, tau_f, 1.0, dt).run(WINDOW[1] + 10)
    assert abs(passed(result.arrived) - expected) <= (WINDOW[1] - WINDOW[0]) / 100, (passed(result.arrived), expected)
    fluid = LwrEngine(network, deps, tau_f, 0.5, WINDOW[1] + 10).run()
    assert abs(passed(fluid.arrived) - expected) <= (WINDOW[1] - WINDOW[0]) / 100 + 1


def test_a_merged_link_is_split_onto_its_edges_conserving_its_measures(tmp_path):
    """AB (100 m) - BC (5 m) - CD (100 m), joined without a choice: BC joins AB (the tie
    goes upstream), and per period the two edges hold exactly the link's time spent,
    distance and standing time, by length; their counts chain through the boundary."""
    network = lift_network(short_net(tmp_path), tau_f=1.67)
    joins = network.links["AB"].length - 105.0  # the internal lane between AB and BC
    assert network.merged == (("AB", "BC"),) and 0.0 <= joins < 1.0
    route = network.link_route(("AB", "BC", "CD"))
    assert route == ("AB", "CD")
    deps = [Departure(f"v{k}", 1.5 * k, route) for k in range(400)]
    sums = EdgeSums(network, 60.0, 900.0, deps)
    Engine(network, deps, 1.67, 1.0, 0.25, observer=sums).run(900.0)
    parts, rows = per_edge(sums.rows, network)
    assert list(parts) == ["AB", "BC", "CD"]
    tables = tables_of(rows, list(parts))
    for k, row in tables_of(sums.rows, sums.links)["AB"].items():
        ab, bc = tables["AB"][k], tables["BC"][k]
        for field in range(3):
            assert ab[field] + bc[field] == pytest.approx(row[field], rel=1e-12)
            assert bc[field] == pytest.approx(row[field] * 5.0 / 105.0, rel=1e-12)  # by the edges' lengths
        assert (ab[3], ab[5], bc[6]) == (row[3], row[5], row[6])  # departed, entered on AB; left off BC
        assert ab[6] == bc[5] == row[6] + row[4]  # what leaves the link went through the boundary


def test_a_run_on_a_net_with_a_short_edge_has_every_edge(tmp_path):
    """Through ``liftbench run``: the edge table has AB, BC and CD for every model, lwr's
    vehicle-seconds over them are the vehicles' free-flow time on them (it counts points),
    lift's micro's (both count a vehicle on every edge it overlaps, the 5 m edge BC too: a
    rear's 5 m more on each edge), and the manifest lists the merged chain."""
    net = short_net(tmp_path / "net")
    (tmp_path / "r.xml").write_text('<routes><flow id="f" begin="0" end="600" period="6" departSpeed="max">'
                                    '<route edges="AB BC CD"/></flow></routes>')
    (tmp_path / "s.yaml").write_text(f"name: short\nkind: sumo\nnet: {net}\nroutes: [r.xml]\nhorizon: 900\n")
    proc = liftbench("run", str(tmp_path / "s.yaml"), "--models", "micro,lift,lwr", "--out", str(tmp_path / "out"),
                     "--no-progress")
    assert proc.returncode == 0, proc.stderr
    run = (tmp_path / "out" / "short" / "latest").resolve()
    table = Run.load(run).table
    assert {(m, e) for m, e in zip(table["model"], table["edge"])} == {
        (m, e) for m in ("micro", "lift", "lwr") for e in ("AB", "BC", "CD")}
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["model_facts"]["lift"]["merged_chains"] == [["AB", "BC"]]
    assert manifest["model_facts"]["lwr"]["merged_chains"] == [["AB", "BC"]]
    assert any("AB + BC" in note for note in manifest["notes"])
    seconds = table.groupby(["model", "edge"])["sampled_seconds"].sum()
    assert seconds["lwr"].sum() == pytest.approx(100 * 205.0 / 13.9, rel=0.03)  # 100 vehicles' free-flow time
    for edge in ("AB", "BC", "CD"):  # BC: 5 m + the rear's 5 m, 0.7 s a vehicle, where its length's share had 0.36 s
        assert seconds["lift"][edge] == pytest.approx(seconds["micro"][edge], rel=0.05), edge


def test_a_stub_before_a_signal_holds_its_vehicles_as_micro_counts_them(tmp_path):
    """A 0.2 m stub X ending at a traffic light: micro's first standing vehicle stops a metre
    before the line (calibrate's ``stop_offset``), on the junction's internal lane before X,
    which SUMO's edgeData counts on no edge, so X holds each vehicle only while it passes
    (Wildau's 311298685: 109 s in micro, 714 s in lift). With that offset lift counts its
    head there too: on X it is within a fifth of micro (7 %), where it was 2.8 times it."""
    import yaml

    net = stub_net(tmp_path / "net", 0.2, 1, signal=True)
    (tmp_path / "r.xml").write_text(
        '<routes><flow id="f" begin="0" end="600" period="4" departSpeed="max"><route edges="P1 X S1"/></flow>'
        '<flow id="g" begin="0" end="600" period="6" departSpeed="max"><route edges="P2 X S2"/></flow></routes>')
    (tmp_path / "s.yaml").write_text(f"name: stub\nkind: sumo\nnet: {net}\nroutes: [r.xml]\nhorizon: 600\n")
    paper = yaml.safe_load((ROOT / "configs" / "paper.yaml").read_text())
    paper["default"]["lift"]["stop_offset"] = 1.0
    (tmp_path / "offset.yaml").write_text(yaml.safe_dump(paper))
    on_x = {}
    for preset, models in (("paper", "micro,lift"), (str(tmp_path / "offset.yaml"), "lift")):
        out = tmp_path / Path(preset).stem
        proc = liftbench("run", str(tmp_path / "s.yaml"), "--models", models, "--params", preset, "--out", str(out),
                         "--no-progress")
        assert proc.returncode == 0, proc.stderr
        table = Run.load((out / "stub" / "latest").resolve()).table
        for model in models.split(","):
            on_x[(model, Path(preset).stem)] = table[(table["model"] == model) & (table["edge"] == "X")][
                "sampled_seconds"].sum()
    micro = on_x[("micro", "paper")]
    assert on_x[("lift", "paper")] > 2 * micro, on_x  # the head counted on X while it waits (2.8 times)
    assert on_x[("lift", "offset")] == pytest.approx(micro, rel=0.2), on_x
