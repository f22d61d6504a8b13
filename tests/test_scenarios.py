"""Scenario generation: exact geometry, signal plans as SUMO runs them, reproducible files."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pandas as pd
import pytest
import sumolib

from lift_bench.scenarios import build, load_scenario


@pytest.fixture(scope="module")
def corridor(tmp_path_factory):
    return build(load_scenario("corridor"), tmp_path_factory.mktemp("b") / "corridor")


@pytest.fixture(scope="module")
def lanedrop(tmp_path_factory):
    return build(load_scenario("lanedrop"), tmp_path_factory.mktemp("b") / "lanedrop")


def test_rebuild_is_byte_identical(tmp_path, corridor):
    again = build(load_scenario("corridor"), tmp_path / "again")
    names = sorted(p.name for p in corridor.folder.iterdir())
    assert names == sorted(p.name for p in again.folder.iterdir())
    assert "corridor.net.xml" in names and "departures.csv" in names
    for name in names:
        assert (corridor.folder / name).read_bytes() == (again.folder / name).read_bytes(), name


def test_other_seed_changes_departures_only(tmp_path, corridor):
    other = build(dataclasses.replace(load_scenario("corridor"), seed=7), tmp_path / "s7")
    assert (other.net).read_bytes() == corridor.net.read_bytes()
    assert other.departures.read_bytes() != corridor.departures.read_bytes()


def test_corridor_geometry_is_exact(corridor):
    net = sumolib.net.readNet(str(corridor.net), withInternal=True)
    for i in range(1, 7):
        edge = net.getEdge(f"L{i}")
        assert edge.getLaneNumber() == 1
        assert edge.getLength() == pytest.approx(110.0, abs=0.005)
        assert edge.getSpeed() == pytest.approx(12.5)
    internal = [e for e in net.getEdges(withInternal=True) if e.getFunction() == "internal"]
    at_signals = [e for e in internal if e.getID().startswith(":J")]
    assert len(at_signals) == 6  # five main movements and the minor street's turn at J3
    for edge in at_signals:
        for lane in edge.getLanes():
            assert lane.getLength() == pytest.approx(15.0, abs=0.005), lane.getID()
    (entry,) = [e for e in internal if not e.getID().startswith(":J")]  # L0 -> L1, a plain join
    assert entry.getID().startswith(":n0") and entry.getLanes()[0].getLength() < 1.0
    assert net.getEdge("M").getLength() == pytest.approx(200.0, abs=0.005)
    assert net.getEdge("L0").getLength() == pytest.approx(200.0, abs=0.005)  # entry edge, not observed
    assert [e.getID() for e in net.getEdge("L0").getOutgoing()] == ["L1"]
    assert [e.getID() for e in net.getEdge("L3").getOutgoing()] == ["L4"]
    assert [e.getID() for e in net.getEdge("M").getOutgoing()] == ["L4"]
    assert not net.getEdge("L6").getOutgoing()


def test_signal_plans_read_back_from_net(corridor):
    net = sumolib.net.readNet(str(corridor.net), withPrograms=True)
    for i in range(1, 6):
        tls = net.getTLS(f"J{i}")
        (program,) = tls.getPrograms().values()
        assert float(program.getOffset()) == 5.0 * (i - 1)
        phases = [(p.duration, p.state) for p in program.getPhases()]
        if i == 3:
            assert phases == [(22, "Gr"), (3, "yr"), (5, "rr"), (22, "rG"), (3, "ry"), (5, "rr")]
            links = {c[0].getEdge().getID(): c[2] for c in tls.getConnections()}
            assert links == {"L3": 0, "M": 1}
        else:
            assert phases == [(22, "G"), (3, "y"), (35, "r")]
        assert sum(d for d, _ in phases) == 60


SIGNAL_PROBE = """
import sys, libsumo, sumolib
libsumo.start([sumolib.checkBinary("sumo"), "-n", sys.argv[1], "--step-length", "1", "--no-step-log"])
onsets = {}
previous = {}
for t in range(0, 121):
    libsumo.simulationStep()  # processes time t; the state read now is the one set at t
    for tl in libsumo.trafficlight.getIDList():
        state = libsumo.trafficlight.getRedYellowGreenState(tl)
        if state != previous.get(tl):
            onsets.setdefault(tl, []).append((t, state))
            previous[tl] = state
libsumo.close()
print(repr(onsets))
"""


def test_signals_as_sumo_runs_them(corridor):
    """Green of J_i starts at 5 (i - 1) s in SUMO itself (the offset sign is easy to get wrong)."""
    out = subprocess.run([sys.executable, "-c", SIGNAL_PROBE, str(corridor.net)], capture_output=True, text=True)
    onsets = eval(out.stdout.strip().splitlines()[-1])
    for i in (1, 2, 4, 5):
        start = 5 * (i - 1)
        assert [t for t, s in onsets[f"J{i}"] if s == "G"][:2] == [start, start + 60]
        assert [t for t, s in onsets[f"J{i}"] if s == "y"][0] == start + 22
        assert (start + 25, "r") in onsets[f"J{i}"]
    j3 = [(t, s) for t, s in onsets["J3"] if t >= 10][:6]
    assert j3 == [(10, "Gr"), (32, "yr"), (35, "rr"), (40, "rG"), (62, "ry"), (65, "rr")]


def test_departures_follow_the_rates(corridor):
    deps = pd.read_csv(corridor.departures)
    scenario = load_scenario("corridor")
    assert deps["depart"].is_monotonic_increasing
    assert deps["id"].is_unique
    for name, route in scenario.demand.routes.items():
        sub = deps[deps["route"] == name]
        assert (sub["edges"] == " ".join(route.edges)).all()
        for k, rate in enumerate(route.rates):
            n = ((sub["depart"] >= k * 900) & (sub["depart"] < (k + 1) * 900)).sum()
            expected = rate / 4
            assert abs(n - expected) <= 4 * expected**0.5 + 1, (name, k, n, expected)


def test_route_file_matches_departures_table(corridor):
    deps = pd.read_csv(corridor.departures)
    vehicles = list(sumolib.xml.parse_fast(str(corridor.routes), "vehicle", ["id", "route", "depart", "departLane"]))
    assert [v.id for v in vehicles] == list(deps["id"])
    assert [float(v.depart) for v in vehicles] == list(deps["depart"])


def test_lanedrop_alternates_lanes_and_merges_left_priority(lanedrop):
    deps = pd.read_csv(lanedrop.departures)
    assert list(deps["depart_lane"][:6]) == [0, 1, 0, 1, 0, 1]
    net = sumolib.net.readNet(str(lanedrop.net))
    assert [net.getEdge(e).getLaneNumber() for e in ("E0", "E1", "E2", "B", "X")] == [2, 2, 2, 1, 1]
    assert [round(net.getEdge(e).getLength(), 2) for e in ("E0", "E1", "E2", "B")] == [105, 30, 105, 50]
    merge = {c.getFromLane().getIndex(): c.getState() for c in net.getEdge("E2").getConnections(net.getEdge("B"))}
    assert merge == {0: "m", 1: "M"}  # right lane yields to the left lane


def test_horizon_cuts_departures(tmp_path):
    short = build(dataclasses.replace(load_scenario("corridor"), horizon=600.0), tmp_path / "short")
    full = pd.read_csv(build(load_scenario("corridor"), tmp_path / "full").departures)
    cut = pd.read_csv(short.departures)
    assert cut["depart"].max() < 600
    pd.testing.assert_frame_equal(cut, full[full["depart"] < 600].reset_index(drop=True))


def test_the_paper_scenarios_have_nothing_lift_leaves_out(corridor, lanedrop):
    """No yielding movement, no actuated signal: LIFT models all of both paper networks
    (the lane drop's merge has a major link, the corridor's minor street its own green)."""
    from lift_bench.models.lift.unmodelled import notes

    assert notes(corridor.net) == [] and notes(lanedrop.net) == []
