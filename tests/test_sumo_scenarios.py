"""Scenario kinds ``sumo`` (a user's own files) and ``grid`` (netgenerate), built for real."""

from __future__ import annotations

import dataclasses
import json
import textwrap
from pathlib import Path

import pandas as pd
import pytest
import sumolib

from lift_bench.evaluate import Run
from lift_bench.presets import load_preset
from lift_bench.models.lift.unmodelled import notes
from lift_bench.scenarios import build, load_scenario
from lift_bench.scenarios.grid import departure_times, random_walk
from lift_bench.scenarios.routes import vehicle_mix
from lift_bench.sumo_tools import run_tool

from .conftest import ROOT, liftbench, liftbench_here

ROUTES = """\
<routes>
    <vType id="car" length="5" minGap="2.5"/>
    <vType id="truck" length="12" minGap="3" vClass="truck"/>
    <vTypeDistribution id="mix">
        <vType id="small" length="4" minGap="2.5" probability="0.5"/>
        <vType id="large" length="6" minGap="2.5" probability="0.5"/>
    </vTypeDistribution>
    <route id="across" edges="A0B0 B0C0"/>
    <routeDistribution id="either">
        <route id="straight" edges="A1B1 B1C1" probability="0.5"/>
        <route id="turn" edges="A1B1 B1B2" probability="0.5"/>
    </routeDistribution>
    <flow id="main" type="car" begin="0" end="300" vehsPerHour="360" route="across"/>
    <flow id="heavy" type="truck" begin="0" end="300" number="5" from="C2B2" to="B2A2"/>
    <vehicle id="picky" depart="10" type="mix" route="either"/>
    <trip id="lone" depart="20" from="A0A1" to="C1C2"/>
</routes>
"""


def grid_files(folder: Path, tls_layout: str = "incoming", tls_type: str = "static", sidewalks: bool = False) -> Path:
    """A 3x3 signalized netgenerate grid (no fringe edges) in ``folder``; the net's path."""
    folder.mkdir(parents=True, exist_ok=True)
    run_tool("netgenerate", [
        "--grid", "--grid.number", "3", "--grid.length", "150", "--default-junction-type", "traffic_light",
        "--tls.layout", tls_layout, "--tls.default-type", tls_type, "--no-turnarounds", "true",
        "--sidewalks.guess", str(sidewalks).lower(), "--crossings.guess", str(sidewalks).lower(),
        "--output-file", "net.xml",
    ], cwd=folder)
    return folder / "net.xml"


@pytest.fixture(scope="module")
def user_folder(tmp_path_factory) -> Path:
    """A user's folder, named with a comma and a space, with a net, routes and a sumocfg."""
    folder = tmp_path_factory.mktemp("user") / "my files, v2"
    grid_files(folder)
    (folder / "demand.rou.xml").write_text(ROUTES)
    (folder / "my.sumocfg").write_text(textwrap.dedent("""\
        <configuration>
            <input><net-file value="net.xml"/><route-files value="demand.rou.xml"/></input>
            <time><begin value="0"/><end value="600"/></time>
        </configuration>
    """))
    (folder / "scenario.yaml").write_text(textwrap.dedent("""\
        name: mine
        kind: sumo
        net: net.xml
        routes: [demand.rou.xml]
        horizon: 600
        seed: 3
    """))
    return folder


@pytest.fixture(scope="module")
def built_mine(user_folder, tmp_path_factory):
    return build(load_scenario(user_folder / "scenario.yaml"), tmp_path_factory.mktemp("b") / "mine")


def test_sumocfg_and_yaml_name_the_same_files(user_folder):
    from_cfg = load_scenario(user_folder / "my.sumocfg")
    from_yaml = load_scenario(user_folder / "scenario.yaml")
    assert (from_cfg.name, from_cfg.kind, from_cfg.horizon) == ("my", "sumo", 600.0)
    assert from_cfg.layout.net == from_yaml.layout.net == (user_folder / "net.xml").resolve()
    assert from_cfg.layout.routes == from_yaml.layout.routes


def test_duarouter_expands_every_kind_of_demand(built_mine):
    deps = pd.read_csv(built_mine.departures)
    # 360 veh/h for 300 s is 30 vehicles, 5 trucks, one vehicle, one trip
    assert len(deps) == 30 + 5 + 1 + 1
    groups = deps.groupby("route")["id"].count().to_dict()
    assert groups == {"main": 30, "heavy": 5, "either": 1, "A0A1>C1C2": 1}
    assert (deps[deps["route"] == "main"]["edges"] == "A0B0 B0C0").all()
    picky = deps[deps["id"] == "picky"].iloc[0]
    assert picky["type"] in ("small", "large")  # the distributions are drawn once, at build
    assert picky["edges"] in ("A1B1 B1C1", "A1B1 B1B2")
    assert deps["depart"].is_monotonic_increasing and (deps["depart"] < 600).all()
    text = built_mine.routes.read_text()
    assert "Distribution" not in text and "<flow" not in text and "<trip" not in text
    assert sorted(p.name for p in (built_mine.folder / "inputs").iterdir()) == ["routes0.xml"]


def test_vehicle_mix_is_demand_weighted(built_mine):
    mix = vehicle_mix(built_mine.routes)
    counts = {t.id: t.vehicles for t in mix.types}
    drawn = "small" if "small" in counts else "large"
    assert counts == {"car": 30, "truck": 5, drawn: 1, "DEFAULT_VEHTYPE": 1}  # the trip has no type
    sizes = {t.id: t.effective_length for t in mix.types}
    expected = sum(sizes[t] * n for t, n in counts.items()) / sum(counts.values())
    assert mix.effective_length == pytest.approx(expected)
    assert "warning" in mix.note()  # 7.5 m against 15 m


def test_rebuild_is_byte_identical(user_folder, built_mine, tmp_path):
    again = build(load_scenario(user_folder / "scenario.yaml"), tmp_path / "again")
    files = sorted(p.relative_to(built_mine.folder) for p in built_mine.folder.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(again.folder) for p in again.folder.rglob("*") if p.is_file())
    for name in files:
        assert (built_mine.folder / name).read_bytes() == (again.folder / name).read_bytes(), name


def test_a_run_of_a_sumocfg_drives_every_departure_in_every_model(user_folder, tmp_path):
    """As a new user, naming the sumocfg, in a folder of one's own: every model drives each
    of its 37 departures (types and routes drawn from distributions); compare and report on
    a sumocfg are the README's own-network test's (test_osm)."""
    cfg = str(user_folder / "my.sumocfg")
    proc = liftbench("run", cfg, "--no-progress", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    run = (tmp_path / "results" / "my" / "latest").resolve()
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["kind"] == "sumo" and manifest["vehicles"] == 37
    assert manifest["effective_length"] == pytest.approx(vehicle_mix(run / "scenario" / "my.rou.xml").effective_length)
    assert any("vehicle types" in n for n in manifest["notes"]) and "note: " in proc.stderr
    for model in manifest["models"]:
        assert (run / model / "tripinfo.xml").read_text().count("<tripinfo ") == 37, model


def test_permissive_greens_are_noted_and_protected_ones_are_not(tmp_path):
    assert notes(grid_files(tmp_path / "i", "incoming")) == []
    (note,) = notes(grid_files(tmp_path / "o", "opposites"))
    assert "yield in SUMO" in note and "lift and lwr have no yielding" in note
    (note,) = notes(grid_files(tmp_path / "o", "opposites"), {"left": (7.7, 2.9, 0.9, "lag", 0.0),
                                                              "right": (9.3, 2.5, 1.1, "harders", 0.0)})
    assert "yield in SUMO" in note and "lift and lwr yield there too" in note
    assert "left 7.7 s / 2.9 s (lag rule)" in note and "right 9.3 s / 2.5 s (Harders gate)" in note
    # lwr's note names its own rule: Harders' capacity for every kind, not LIFT's gate
    from lift_bench.models.lwr_model import RULES, _gaps
    from lift_bench.presets import load_preset

    (note,) = notes(grid_files(tmp_path / "o", "opposites"), _gaps(load_preset("paper").for_scenario("grid")), RULES)
    assert "Harders gate" not in note and "left 7.7 s / 2.9 s (Harders' capacity)" in note


def test_actuated_signals_are_noted(tmp_path):
    (note,) = notes(grid_files(tmp_path, tls_type="actuated"))
    assert "9 traffic light(s) are not fixed-time" in note and "as fixed-time" in note


def test_grid_departures_follow_the_profile_exactly():
    import numpy as np

    from lift_bench.config import GridDemand

    demand = GridDemand(vehicles=101, interval=100.0, profile=[1.0, 2.0, 0.0, 1.0])
    times = departure_times(demand, np.random.default_rng(0))
    assert len(times) == 101
    per_interval = np.bincount((times // 100).astype(int), minlength=4)
    assert per_interval.tolist() == [25, 51, 0, 25]  # 25.25 / 50.5 / 0 / 25.25, largest remainder
    assert (np.diff(times) >= 0).all()


def test_random_walks_turn_with_the_shares(tmp_path):
    import numpy as np

    net = sumolib.net.readNet(str(grid_files(tmp_path)))
    entry = net.getEdge("A0B0")
    rng = np.random.default_rng(1)
    straight = random_walk(entry, {"left": 0.0, "straight": 1.0, "right": 0.0}, rng)
    assert straight == ["A0B0", "B0C0"]
    for _ in range(50):
        walk = random_walk(entry, {"left": 1.0, "straight": 1.0, "right": 1.0}, rng)
        assert len(set(walk)) == len(walk)  # never back onto an edge it used
        for a, b in zip(walk, walk[1:]):
            assert net.getEdge(b) in net.getEdge(a).getOutgoing()


def test_builtin_grid_runs_every_model_for_ten_minutes(tmp_path):
    proc = liftbench("run", "grid", "--horizon", "600", "--out", str(tmp_path), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    run = (tmp_path / "grid" / "latest").resolve()
    departures = len(pd.read_csv(run / "scenario" / "departures.csv"))
    assert departures > 300
    for model in ("micro", "meso", "meso-ltm", "lift", "lwr"):
        assert (run / model / "tripinfo.xml").read_text().count("<tripinfo ") == departures, model
    edges = Run.load(run).table
    assert edges["edge"].nunique() == 2 * 2 * 4 * 3 + 4 * 4 * 2  # 48 grid links, 32 entry and exit edges


def test_presets_fall_back_to_the_kind_then_default(tmp_path):
    paper = load_preset("paper")
    assert paper.for_scenario("my-copy", "lanedrop") == paper.for_scenario("lanedrop")
    mine, corridor = paper.for_scenario("anything", "sumo"), paper.for_scenario("corridor")
    assert mine == paper.for_scenario("grid") and mine.micro == corridor.micro and mine.meso == corridor.meso
    # the corridor's LIFT, counting a vehicle on an edge until its rear has left, as SUMO's edgeData does
    assert mine.lift == dataclasses.replace(corridor.lift, rear_on_edge=True) and not corridor.lift.rear_on_edge
    copy = tmp_path / "copy.yaml"
    copy.write_text((ROOT / "scenarios" / "lanedrop.yaml").read_text().replace("name: lanedrop", "name: mydrop"))
    sc = load_scenario(copy)
    assert (sc.name, sc.kind) == ("mydrop", "lanedrop")


BAD_ROUTE = '<routes><vehicle id="v" depart="1"><route edges="{edges}"/></vehicle></routes>'
WITH_ADDITIONAL = "name: b\nkind: sumo\nnet: net.xml\nroutes: [r.xml]\nadditional: [a.xml]\nhorizon: 600\n"


@pytest.mark.parametrize("case, files, expected", [
    ("missing net", {"s.yaml": "name: b\nkind: sumo\nnet: nope.net.xml\nroutes: [r.xml]\nhorizon: 600\n"},
     "net: nope.net.xml: no such file"),
    ("unknown edge", {"r.xml": BAD_ROUTE.format(edges="A0B0 NOPE")},
     "The edge 'NOPE' within the route for vehicle 'v' is not known"),
    ("sumocfg without routes", {"s.sumocfg": '<configuration><input><net-file value="net.xml"/></input>'
                                             '<time><end value="600"/></time></configuration>'},
     "the configuration has no routes"),
    ("net without normal edges", {"net.xml": '<net version="1.20"><location netOffset="0,0" convBoundary="0,0,1,1"'
                                             ' origBoundary="0,0,1,1" projParameter="!"/></net>'},
     "the network has no normal edges"),
    ("departs after the horizon", {"r.xml": '<routes><vehicle id="v" depart="900"><route edges="A0B0"/></vehicle>'
                                            '</routes>'},
     "no vehicle departs before the horizon"),
    ("unknown vehicle type", {"r.xml": '<routes><vehicle id="v" depart="1" type="bus"><route edges="A0B0"/>'
                                       '</vehicle></routes>'},
     "The vehicle type 'bus' for vehicle 'v' is not known"),
    ("truncated route file", {"r.xml": '<routes><vehicle id="v" depart="1">'}, "r.xml: not valid XML"),
    ("persons", {"r.xml": '<routes><person id="p" depart="1"><walk edges="A0B0"/></person></routes>'},
     "persons and containers are not supported"),
    ("sumocfg and net", {"s.yaml": "name: b\nkind: sumo\nsumocfg: s.sumocfg\nnet: net.xml\nhorizon: 600\n"},
     "give either sumocfg or net and routes"),
    ("no end and no horizon", {"s.sumocfg": '<configuration><input><net-file value="net.xml"/><route-files '
                                            'value="r.xml"/></input></configuration>'},
     "horizon: is required"),
    ("rail vehicles", {"r.xml": '<routes><vType id="t" vClass="rail"/><vehicle id="v" depart="1" type="t">'
                                '<route edges="A0B0"/></vehicle></routes>'},
     "vClass 'rail' is not road traffic"),
    ("signal program for an unknown light", {"s.yaml": WITH_ADDITIONAL, "a.xml": '<additional><tlLogic id="NOPE" '
                                             'type="static" programID="x" offset="0"><phase duration="30" '
                                             'state="G"/></tlLogic></additional>'},
     "a signal program for traffic light 'NOPE', which the net does not have"),
    ("signal program of the wrong size", {"s.yaml": WITH_ADDITIONAL, "a.xml": '<additional><tlLogic id="B1" '
                                          'type="static" programID="x" offset="0"><phase duration="30" state="G"/>'
                                          '</tlLogic></additional>'},
     "the signal program for traffic light 'B1' has phases of 1 signals"),
    ("truncated additional file", {"s.yaml": WITH_ADDITIONAL, "a.xml": '<additional><busStop id="b"'},
     "a.xml: not valid XML"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, case, files, expected, capsys):
    grid_files(tmp_path)
    (tmp_path / "r.xml").write_text(BAD_ROUTE.format(edges="A0B0 B0C0"))
    target = tmp_path / "s.yaml"
    target.write_text("name: b\nkind: sumo\nnet: net.xml\nroutes: [r.xml]\nhorizon: 600\n")
    for name, text in files.items():
        (tmp_path / name).write_text(text)
        if name.endswith(".sumocfg"):
            target = tmp_path / name
    args = ["run", str(target), "--out", str(tmp_path / "results"), "--no-progress"]
    proc = liftbench_here(capsys, *args)
    assert proc.returncode == 2, (case, proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and expected in lines[0], (case, proc.stderr)
    assert list((tmp_path / "results").glob("*/*/manifest.json")) == []


def test_sidewalks_are_not_lanes_and_walking_areas_not_links(tmp_path):
    """A net with sidewalks and crossings (as OSM imports have): every model runs, and
    LIFT, lwr and the measures count only the car lane of each edge."""
    from lift_bench.models.lift import read_network

    net = grid_files(tmp_path, sidewalks=True)
    assert {e.getLaneNumber() for e in sumolib.net.readNet(str(net)).getEdges(withInternal=False)} == {2}
    network = read_network(net, 7.5, 1.0, 0.0)
    assert len(network.links) == 24 and {spec.lanes for spec in network.links.values()} == {1}
    assert all(not b.startswith(":") for _, b in network.movements)
    (tmp_path / "r.xml").write_text('<routes><flow id="f" begin="0" end="600" vehsPerHour="600" '
                                    'from="A0B0" to="B0C0"/></routes>')
    (tmp_path / "s.yaml").write_text("name: walk\nkind: sumo\nnet: net.xml\nroutes: [r.xml]\nhorizon: 600\n")
    proc = liftbench("run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "res"), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    edges = Run.load(tmp_path / "res" / "walk" / "latest").table
    assert edges["edge"].nunique() == 24 and set(edges["lanes"]) == {1}


def test_sumo_tripinfo_is_completed_with_vehicles_never_inserted(tmp_path):
    """SUMO's meso leaves vehicles still waiting for insertion out of its tripinfo;
    every model's tripinfo must hold every departure (here: 20 vehicles in 1 s on one
    150 m lane, most cannot be inserted within 60 s)."""
    grid_files(tmp_path)
    flood = "".join(f'<vehicle id="v{k}" depart="{k * 0.05:.2f}"><route edges="A0B0 B0C0"/></vehicle>'
                    for k in range(20))
    (tmp_path / "r.xml").write_text(f"<routes>{flood}</routes>")
    (tmp_path / "s.yaml").write_text("name: flood\nkind: sumo\nnet: net.xml\nroutes: [r.xml]\nhorizon: 60\n")
    proc = liftbench("run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "res"), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    run = tmp_path / "res" / "flood" / "latest"
    for model in ("micro", "meso", "meso-ltm", "lift", "lwr"):
        text = (run / model / "tripinfo.xml").read_text()
        assert text.count("<tripinfo ") == 20, model
    assert 'depart="-1.00"' in (run / "meso" / "tripinfo.xml").read_text()  # added, never inserted


def test_buses_on_a_bus_only_street_with_a_bus_stop_run_in_every_model(tmp_path):
    """A user's scenario as SUMO's own scenarios have them (Bologna's Acosta): buses leave a
    street's bus lane for a bus-only street and stop at a bus stop that an additional file
    defines, beside a detector and a car (Bologna's Pasubio defines its buses in an
    additional file). Every model drives every bus and the car: the bus-only street is a
    road of its bus lane (lift and lwr refused its edge before), SUMO's models load the bus
    stop (micro failed on the unknown stop), and the detector, loaded by none, is in the
    notes and writes nothing (the note called the car unloaded too, which duarouter, as
    SUMO, had loaded)."""
    from lift_bench.scenarios.common import element, netconvert, write_xml

    folder = tmp_path / "user"
    folder.mkdir()
    write_xml(folder / "b.nod.xml", "nodes", [element("node", id=k, x=x, y=0.0, type="priority")
                                              for k, x in (("a", 0.0), ("b", 200.0), ("c", 400.0), ("d", 600.0))])
    (folder / "b.edg.xml").write_text(textwrap.dedent("""\
        <edges>
            <edge id="E1" from="a" to="b" numLanes="2" speed="13.89">
                <lane index="0" allow="bus"/>
            </edge>
            <edge id="E2" from="b" to="c" numLanes="1" speed="13.89" allow="bus"/>
            <edge id="E3" from="c" to="d" numLanes="1" speed="13.89"/>
        </edges>
    """))
    netconvert(folder, "b", {"node-files": "b.nod.xml", "edge-files": "b.edg.xml"})
    (folder / "stops.add.xml").write_text(textwrap.dedent("""\
        <additional>
            <busStop id="bs" lane="E3_0" startPos="100" endPos="130"/>
            <inductionLoop id="loop" lane="E3_0" pos="50" period="60" file="loop.out.xml"/>
            <vehicle id="car" depart="30"><route edges="E3"/></vehicle>
        </additional>
    """))
    (folder / "buses.rou.xml").write_text(textwrap.dedent("""\
        <routes>
            <vType id="bus" vClass="bus" length="12" minGap="3"/>
            <flow id="line" type="bus" begin="0" end="240" period="60" departLane="0">
                <route edges="E1 E2 E3"/>
                <stop busStop="bs" duration="10"/>
            </flow>
        </routes>
    """))
    (folder / "s.yaml").write_text(textwrap.dedent("""\
        name: buses
        kind: sumo
        net: b.net.xml
        routes: [buses.rou.xml]
        additional: [stops.add.xml]
        horizon: 420
    """))
    proc = liftbench("run", str(folder / "s.yaml"), "--models", "micro,meso,lift,lwr", "--no-progress", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    run = (tmp_path / "results" / "buses" / "latest").resolve()
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["vehicles"] == 5
    for model in ("micro", "meso", "lift", "lwr"):
        infos = sumolib.xml.parse(str(run / model / "tripinfo.xml"), "tripinfo")
        assert sorted(float(t.arrival) > 0 for t in infos) == [True] * 5, model
    assert (run / "scenario" / "buses.stops.add.xml").read_text().count("<busStop") == 1
    micro = {t.id: float(t.duration) for t in sumolib.xml.parse(str(run / "micro" / "tripinfo.xml"), "tripinfo")}
    lift = {t.id: float(t.duration) for t in sumolib.xml.parse(str(run / "lift" / "tripinfo.xml"), "tripinfo")}
    assert all(micro[v] > lift[v] + 10.0 for v in micro if v != "car")  # micro's buses stop 10 s; lift's drive through
    unloaded = [n for n in manifest["notes"] if "are not loaded" in n]
    assert len(unloaded) == 1 and "inductionLoop x 1 are not loaded" in unloaded[0] and "vehicle" not in unloaded[0].split("are not")[0]
    assert any("stop on the way" in n for n in manifest["notes"])
    assert not list(tmp_path.rglob("loop.out.xml"))


def test_a_signal_program_of_the_additional_files_runs_in_every_model(tmp_path):
    """A user's additional file holds a program for the grid's middle light that keeps it red:
    it replaces the net's own in the scenario's net, so no model lets a vehicle through that
    junction while one beside it arrives in every model."""
    net = grid_files(tmp_path / "user")
    (light,) = [t for t in sumolib.net.readNet(str(net), withPrograms=True).getTrafficLights() if t.getID() == "B1"]
    size = max(index for _, _, index in light.getConnections()) + 1
    (tmp_path / "user" / "red.add.xml").write_text(
        f'<additional><tlLogic id="B1" type="static" programID="mine" offset="0">'
        f'<phase duration="100" state="{"r" * size}"/></tlLogic></additional>')
    (tmp_path / "user" / "r.xml").write_text(
        '<routes><vehicle id="through" depart="1"><route edges="A1B1 B1C1"/></vehicle>'
        '<vehicle id="beside" depart="1"><route edges="A0B0 B0C0"/></vehicle></routes>')
    (tmp_path / "user" / "s.yaml").write_text(
        "name: red\nkind: sumo\nnet: net.xml\nroutes: [r.xml]\nadditional: [red.add.xml]\nhorizon: 300\n")
    proc = liftbench("run", str(tmp_path / "user" / "s.yaml"), "--models", "micro,lift,lwr", "--no-progress",
                     cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    run = (tmp_path / "results" / "red" / "latest").resolve()
    programs = [t for t in sumolib.net.readNet(str(run / "scenario" / "red.net.xml"), withPrograms=True)
                .getTrafficLights() if t.getID() == "B1"][0].getPrograms()
    assert list(programs) == ["mine"]
    for model in ("micro", "lift", "lwr"):
        arrived = {t.id: float(t.arrival) for t in sumolib.xml.parse(str(run / model / "tripinfo.xml"), "tripinfo")}
        assert arrived["beside"] > 0 and arrived["through"] < 0, (model, arrived)


def test_a_configuration_that_begins_late_runs_from_its_begin(tmp_path):
    """SUMO's own scenarios begin late (Wildau's at 53 990 s). A light whose program is red
    for the first minute of its two-minute cycle and green for the second, and a sumocfg
    that begins at 3 660 s, mid-cycle: every model runs from the begin, its times counted
    from it (the vehicle departing at 3 661 s departs at 1 s, the one at 3 600 s is dropped,
    the horizon is end - begin), and the light shows at 0 s what it shows at the begin, so
    the vehicle passes it green in every model (red, had the offset not moved with the
    clock, it would wait until 60 s). Its 330 s run as 300 s, the whole minutes of the edge
    series, and the notes say so (Wildau's 7 010 s were refused as not a multiple of 60 s)."""
    user = tmp_path / "user"
    net = grid_files(user)
    (light,) = [t for t in sumolib.net.readNet(str(net), withPrograms=True).getTrafficLights() if t.getID() == "B1"]
    size = max(index for _, _, index in light.getConnections()) + 1
    (user / "cycle.add.xml").write_text(
        f'<additional><tlLogic id="B1" type="static" programID="late" offset="0">'
        f'<phase duration="60" state="{"r" * size}"/><phase duration="60" state="{"G" * size}"/>'
        f'</tlLogic></additional>')
    (user / "r.xml").write_text(
        '<routes><vehicle id="early" depart="3600"><route edges="A0B0 B0C0"/></vehicle>'
        '<vehicle id="through" depart="3661"><route edges="A1B1 B1C1"/></vehicle></routes>')
    (user / "late.sumocfg").write_text(
        '<configuration><input><net-file value="net.xml"/><route-files value="r.xml"/>'
        '<additional-files value="cycle.add.xml"/></input>'
        '<time><begin value="3660"/><end value="3990"/></time></configuration>')
    proc = liftbench("run", str(user / "late.sumocfg"), "--models", "micro,lift,lwr", "--no-progress", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    run = (tmp_path / "results" / "late" / "latest").resolve()
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["horizon_s"] == 300 and manifest["vehicles"] == 1  # 330 s, to the whole minute below
    assert any("begins at 3660 s" in n for n in manifest["notes"])
    assert any("covers 300 s of the configuration's 330 s" in n for n in manifest["notes"])
    assert pd.read_csv(run / "scenario" / "departures.csv")["depart"].tolist() == [1.0]
    for model in ("micro", "lift", "lwr"):
        (info,) = sumolib.xml.parse(str(run / model / "tripinfo.xml"), "tripinfo")
        assert 1.0 <= float(info.depart) <= 2.0 and 0 < float(info.arrival) < 40, (model, info)  # lwr: its step


def test_a_rail_crossing_stays_open_in_every_model(tmp_path):
    """An OSM import with a railway (Wildau's, in SUMO's public scenarios) has rail crossings,
    whose road links name a traffic light the net has no program for: SUMO builds its logic
    from the trains, and liftbench runs none. lift and lwr refused the net (a KeyError in
    their input check); now a car crosses as in micro, without a stop."""
    from lift_bench.scenarios.common import element, netconvert, write_xml

    folder = tmp_path / "user"
    folder.mkdir()
    write_xml(folder / "x.nod.xml", "nodes", [
        element("node", id=k, x=x, y=y, type="rail_crossing" if k == "b" else "priority")
        for k, x, y in (("a", 0.0, 0.0), ("b", 200.0, 0.0), ("c", 400.0, 0.0), ("s", 200.0, -200.0), ("n", 200.0, 200.0))])
    (folder / "x.edg.xml").write_text(textwrap.dedent("""\
        <edges>
            <edge id="R1" from="a" to="b" numLanes="1" speed="13.89"/>
            <edge id="R2" from="b" to="c" numLanes="1" speed="13.89"/>
            <edge id="T1" from="s" to="b" numLanes="1" speed="20" allow="rail"/>
            <edge id="T2" from="b" to="n" numLanes="1" speed="20" allow="rail"/>
        </edges>
    """))
    netconvert(folder, "x", {"node-files": "x.nod.xml", "edge-files": "x.edg.xml"})
    net = (folder / "x.net.xml").read_text()
    assert 'type="rail_crossing"' in net and "<tlLogic" not in net and 'tl="b"' in net
    (folder / "r.xml").write_text('<routes><vehicle id="car" depart="1"><route edges="R1 R2"/></vehicle></routes>')
    (folder / "s.yaml").write_text("name: rail\nkind: sumo\nnet: x.net.xml\nroutes: [r.xml]\nhorizon: 120\n")
    proc = liftbench("run", str(folder / "s.yaml"), "--models", "micro,lift,lwr", "--no-progress", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    run = (tmp_path / "results" / "rail" / "latest").resolve()
    for model in ("micro", "lift", "lwr"):
        (info,) = sumolib.xml.parse(str(run / model / "tripinfo.xml"), "tripinfo")
        assert 0 < float(info.duration) < 400 / 13.89 + 5, (model, info)  # free flow, no stop


def test_a_bicycle_on_a_bike_only_street_is_refused_in_one_line_by_the_link_models(tmp_path):
    """Doerpfeldstr's bicycles (SUMO's public scenarios) ride bike-only streets, which are not
    roads of lift, lwr or uxsim: each refuses the run in one line before it starts (uxsim
    failed with a KeyError in its plan), and micro's run is published."""
    from lift_bench.models import MODELS
    from lift_bench.scenarios.common import element, netconvert, write_xml

    folder = tmp_path / "user"
    folder.mkdir()
    write_xml(folder / "k.nod.xml", "nodes", [element("node", id=k, x=x, y=0.0, type="priority")
                                              for k, x in (("a", 0.0), ("b", 200.0), ("c", 400.0))])
    (folder / "k.edg.xml").write_text('<edges><edge id="AB" from="a" to="b" speed="13.89"/>'
                                      '<edge id="BC" from="b" to="c" speed="5" allow="bicycle"/></edges>')
    netconvert(folder, "k", {"node-files": "k.nod.xml", "edge-files": "k.edg.xml"})
    (folder / "r.xml").write_text('<routes><vType id="bike" vClass="bicycle"/>'
                                  '<vehicle id="b" type="bike" depart="1"><route edges="AB BC"/></vehicle></routes>')
    (folder / "s.yaml").write_text("name: bikes\nkind: sumo\nnet: k.net.xml\nroutes: [r.xml]\nhorizon: 120\n")
    refusing = ["lift", "lwr", *(["uxsim"] if "uxsim" in MODELS else [])]
    proc = liftbench("run", str(folder / "s.yaml"), "--models", ",".join(["micro", *refusing]), "--no-progress",
                     cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error: ")]
    assert sorted(line.split(":")[1].strip() for line in errors) == sorted(f"model {m}" for m in refusing), errors
    assert all("refused by its input check" in line and "edge 'BC', which is not a road edge" in line
               for line in errors), errors
    run = (tmp_path / "results" / "bikes" / "latest").resolve()
    assert (run / "micro" / "tripinfo.xml").is_file()


def test_a_bus_turns_where_only_its_bus_lane_leads_in_every_model(tmp_path):
    """TAVF Hamburg (SUMO's public scenarios): its buses turn left from a street's bus lane,
    the only lane with a connection that way. lift and lwr refused every route that took it
    ("the network does not connect"); now the bus drives it in every model, beside a car
    going straight from the car lane."""
    from lift_bench.scenarios.common import element, netconvert, write_xml

    folder = tmp_path / "user"
    folder.mkdir()
    write_xml(folder / "h.nod.xml", "nodes", [element("node", id=k, x=x, y=y, type="priority")
                                              for k, x, y in (("a", 0.0, 0.0), ("b", 200.0, 0.0), ("c", 400.0, 0.0),
                                                              ("d", 200.0, 200.0))])
    (folder / "h.edg.xml").write_text(textwrap.dedent("""\
        <edges>
            <edge id="E1" from="a" to="b" numLanes="2" speed="13.89"><lane index="0" allow="bus"/></edge>
            <edge id="E2" from="b" to="c" numLanes="1" speed="13.89"/>
            <edge id="E3" from="b" to="d" numLanes="1" speed="13.89"/>
        </edges>
    """))
    (folder / "h.con.xml").write_text('<connections><connection from="E1" to="E2" fromLane="1" toLane="0"/>'
                                      '<connection from="E1" to="E3" fromLane="0" toLane="0"/></connections>')
    netconvert(folder, "h", {"node-files": "h.nod.xml", "edge-files": "h.edg.xml", "connection-files": "h.con.xml"})
    (folder / "r.xml").write_text(
        '<routes><vType id="bus" vClass="bus" length="12" minGap="3"/>'
        '<vehicle id="bus" type="bus" depart="1" departLane="0"><route edges="E1 E3"/></vehicle>'
        '<vehicle id="car" depart="2"><route edges="E1 E2"/></vehicle></routes>')
    (folder / "s.yaml").write_text("name: turn\nkind: sumo\nnet: h.net.xml\nroutes: [r.xml]\nhorizon: 120\n")
    proc = liftbench("run", str(folder / "s.yaml"), "--models", "micro,lift,lwr", "--no-progress", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    run = (tmp_path / "results" / "turn" / "latest").resolve()
    for model in ("micro", "lift", "lwr"):
        arrived = {t.id: float(t.arrival) for t in sumolib.xml.parse(str(run / model / "tripinfo.xml"), "tripinfo")}
        assert arrived["bus"] > 0 and arrived["car"] > 0, (model, arrived)
