"""micro-twin: micro on departures each moved within half a second, its distance to micro
the reference's own spread."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

from lift_bench.models.micro_twin import TWIN_JITTER, jittered_routes

from .conftest import liftbench

ROUTES = """<?xml version="1.0" encoding="UTF-8"?>
<routes>
    <vType id="car" length="5"/>
    <vehicle id="a" depart="0.10"><route edges="e1 e2"/></vehicle>
    <vehicle id="b" depart="0.30"><route edges="e1 e2"/></vehicle>
    <vehicle id="c" depart="0.50"><route edges="e1 e2"/></vehicle>
    <route id="r" edges="e1 e3"/>
    <trip id="d" depart="10.00" from="e1" to="e3"/>
    <vehicle id="e" depart="triggered" route="r"/>
    <vehicle id="f" depart="10.20" route="r"/>
</routes>
"""


def _departs(path):
    return [(e.tag, e.get("id"), e.get("depart")) for e in ET.parse(path).getroot()]


def test_jitter_moves_each_departure_within_its_bound_and_keeps_definitions_in_place(tmp_path):
    source = tmp_path / "in.rou.xml"
    source.write_text(ROUTES)
    out = jittered_routes(source, 42, tmp_path / "a" / "twin.rou.xml")
    rows = _departs(out)
    original = {i: float(d) for _, i, d in _departs(source) if d and d[0].isdigit()}
    moved = {i: float(d) for _, i, d in rows if d and d[0].isdigit()}
    assert set(moved) == set(original)
    assert all(abs(moved[i] - original[i]) <= TWIN_JITTER + 0.005 and moved[i] >= 0 for i in moved)
    assert any(abs(moved[i] - original[i]) > 0.01 for i in moved)  # they did move
    tags = [(tag, i) for tag, i, _ in rows]
    assert tags[0] == ("vType", "car") and ("route", "r") in tags  # definitions kept
    assert tags.index(("route", "r")) == 4 and ("vehicle", "e") in tags and rows[tags.index(("vehicle", "e"))][2] == "triggered"
    first_run = [moved[i] for _, i in tags[1:4]]  # a, b, c in any order, sorted by their new times
    assert first_run == sorted(first_run)
    # the same seed, the same file; another seed, other draws
    assert out.read_bytes() == jittered_routes(source, 42, tmp_path / "b" / "twin.rou.xml").read_bytes()
    assert out.read_bytes() != jittered_routes(source, 43, tmp_path / "c" / "twin.rou.xml").read_bytes()


def _desired_departs(tripinfo):
    root = ET.parse(tripinfo).getroot()
    return {t.get("id"): float(t.get("depart")) - float(t.get("departDelay", 0)) for t in root.iter("tripinfo")}


def test_a_run_holds_micro_twin_only_when_named_and_it_drives_the_moved_departures(tmp_path):
    done = liftbench("run", "corridor", "--models", "micro,micro-twin", "--horizon", "300", "--out", str(tmp_path),
                     "--no-progress")
    assert done.returncode == 0, done.stderr
    run = tmp_path / "corridor" / "latest"
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["models"] == ["micro", "micro-twin"]
    assert any(n.startswith("micro-twin is micro with every departure moved") for n in manifest["notes"])
    micro, twin = _desired_departs(run / "micro" / "tripinfo.xml"), _desired_departs(run / "micro-twin" / "tripinfo.xml")
    common = set(micro) & set(twin)
    assert len(common) > 0.9 * len(micro)
    shifts = [twin[v] - micro[v] for v in common]
    assert max(abs(s) for s in shifts) <= TWIN_JITTER + 0.25 + 1e-9  # the draw, then SUMO's step
    assert sum(abs(s) > 0.1 for s in shifts) > len(shifts) / 3
    edges = (run / "micro-twin" / "edgedata.parquet").read_bytes()
    assert edges != (run / "micro" / "edgedata.parquet").read_bytes()
