"""The engines' own reader of a SUMO net (``net_xml``) reads what sumolib's does: the LIFT
network built from either is the same, on nets with signals, permissive greens, priority
junctions, sidewalks and crossings, short edges and merged chains."""

from __future__ import annotations

from pathlib import Path

import pytest
import sumolib

from lift_bench.models.lift import network
from lift_bench.scenarios import build, load_scenario
from lift_bench.sumo_tools import run_tool

from .lift_nets import chain_net
from .test_osm import city_yaml


def netgenerate(folder: Path, *options: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    run_tool("netgenerate", ["--grid", "--grid.number", "3", "--grid.length", "120", *options, "-o", "g.net.xml"],
             cwd=folder)
    return folder / "g.net.xml"


def both_ways(net_file: Path, monkeypatch) -> tuple:
    args = (net_file, 7.5, 1.0, 0.0, 1.0, None, 1.67, (2.6, 4.5))
    ours = network.read_network(*args)
    with monkeypatch.context() as m:
        m.setattr(network, "read_net", lambda f: sumolib.net.readNet(str(f), withInternal=True, withPrograms=True))
        theirs = network.read_network(*args)
    return ours, theirs


@pytest.mark.parametrize("options", [
    ("--default-junction-type", "traffic_light", "--no-turnarounds", "true"),  # permissive lefts
    ("--default-junction-type", "priority", "--sidewalks.guess", "true", "--crossings.guess", "true"),
    ("--default-junction-type", "traffic_light", "--tls.layout", "incoming", "--sidewalks.guess", "true",
     "--crossings.guess", "true", "--grid.attach-length", "40"),
    ("--default-junction-type", "allway_stop", "-L", "2"),
], ids=["signals", "priority-sidewalks", "signals-crossings", "allway-stop"])
def test_generated_nets_read_the_same(tmp_path, monkeypatch, options):
    ours, theirs = both_ways(netgenerate(tmp_path, *options), monkeypatch)
    assert ours.movements and ours == theirs


def test_a_chain_of_short_edges_reads_the_same(tmp_path, monkeypatch):
    net = chain_net(tmp_path, [("A", 300.0, 2), ("X", 3.0, 1), ("Y", 2.5, 2), ("B", 200.0, 1)])
    ours, theirs = both_ways(net, monkeypatch)
    assert ours.merged and ours == theirs


def test_a_real_city_reads_the_same(tmp_path, monkeypatch):
    built = build(load_scenario(city_yaml(tmp_path / "in")), tmp_path / "city")
    ours, theirs = both_ways(built.net, monkeypatch)
    assert len(ours.links) > 500 and ours == theirs
