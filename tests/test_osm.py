"""Real city networks: an OpenStreetMap extract imported as kind ``osm`` runs with every model,
one model's failure is that model's only, SUMO's meso lane-queue crash is guarded, and the
README's "your own network" commands work as written.

``tests/data/osm/monaco-centre.osm`` is map data (c) OpenStreetMap contributors, ODbL (see
the README beside it).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pandas as pd
import pytest
import yaml

from lift_bench import models
from lift_bench.evaluate import Run
from lift_bench.scenarios.common import netconvert

from .conftest import ROOT, liftbench

OSM = ROOT / "tests" / "data" / "osm" / "monaco-centre.osm"
CRASH = ROOT / "tests" / "data" / "meso_lane_queue"
HORIZON = 600


def city_yaml(folder: Path, name: str = "centre", **trips) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"name": name, "kind": "osm", "osm": str(OSM), "horizon": HORIZON, "seed": 1,
                                    "trips": {"period": 1.0, **trips}}))
    return path


@pytest.fixture(scope="module")
def city_run(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("city")
    proc = liftbench("run", str(city_yaml(folder)), "--out", str(folder / "out"), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    return (folder / "out" / "centre" / "latest").resolve()


def test_an_osm_import_rebuilds_byte_identically(tmp_path):
    first, again = (liftbench("build", str(city_yaml(tmp_path / "in")), "--out", str(tmp_path / d)) for d in "ab")
    assert first.returncode == 0 and again.returncode == 0, first.stderr + again.stderr
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(tmp_path / "b") for p in (tmp_path / "b").rglob("*") if p.is_file())
    assert {str(f) for f in files} >= {"centre.net.xml", "centre.rou.xml", "departures.csv", "inputs/trips.xml"}
    for name in files:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_every_model_runs_on_a_real_city(city_run):
    """All installed models ran; every tripinfo holds every departure once; the edge table has
    every road edge for every model; the short edges, how lift, lwr and uxsim read SUMO's
    yielding and the meso lane-queue guard are in the notes and the manifest."""
    manifest = json.loads((city_run / "manifest.json").read_text())
    assert manifest["models"] == list(models.DEFAULT_MODELS) and not manifest["failed_models"]
    departures = set(pd.read_csv(city_run / "scenario" / "departures.csv", dtype=str)["id"])
    assert len(departures) == HORIZON  # one trip a second
    for model in manifest["models"]:
        ids = re.findall(r'<tripinfo id="([^"]+)"', (city_run / model / "tripinfo.xml").read_text())
        assert len(ids) == len(set(ids)) and set(ids) == departures, model
    table = Run.load(city_run).edge_store.read(manifest["models"], columns=["edge"])
    edges = table.groupby("model")["edge"].nunique()
    assert set(edges) == {table["edge"].nunique()} and table["edge"].nunique() > 500
    facts = manifest["model_facts"]
    assert facts["lift"]["raised_storage"] and facts["meso"]["lane_queue_off_for"]
    notes = " ".join(manifest["notes"])
    assert "store more than k_j L" in notes and "without lane queues" in notes
    assert "lift and lwr yield there too" in notes
    assert ("UXsim has no yielding" in notes) == ("uxsim" in manifest["models"])


def test_compare_and_report_work_on_a_real_city(city_run):
    """The report draws compare's view too: its tables and figures are on the page."""
    proc = liftbench("report", str(city_run), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    page = (city_run / "report.md").read_text()
    assert "### The whole network" in page and "## What to know before reading the numbers" in page
    assert "Edges shown: the 12 of" in page and "vht_diff_pct" in page and "![heat map]" in page
    network = pd.read_csv(city_run / "compare-300s-t60" / "network.csv")
    assert set(network["model"]) == set(Run.load(city_run).manifest["models"])


def crash_scenario(folder: Path, guard: bool, routes: str | None = None) -> list[str]:
    """The minimal net on which SUMO 1.28's meso crashes with lane queues (docs/known-sumo-
    issues.md), as kind sumo, and a preset whose meso guards against it or not."""
    folder.mkdir(parents=True, exist_ok=True)
    for f in CRASH.glob("*.xml"):
        (folder / f.name).write_text(f.read_text())
    netconvert(folder, "min", {"node-files": "min.nod.xml", "edge-files": "min.edg.xml",
                               "connection-files": "min.con.xml"})
    if routes is not None:
        (folder / "min.rou.xml").write_text(routes)
    (folder / "s.yaml").write_text("name: crash\nkind: sumo\nnet: min.net.xml\nroutes: [min.rou.xml]\nhorizon: 300\n")
    preset = yaml.safe_load((ROOT / "configs" / "paper.yaml").read_text())
    preset["default"]["meso"]["lane_queue_guard"] = guard
    (folder / "p.yaml").write_text(yaml.safe_dump(preset))
    return ["run", str(folder / "s.yaml"), "--params", str(folder / "p.yaml"), "--out", str(folder / "out"),
            "--no-progress"]


def test_the_meso_lane_queue_crash_is_guarded(tmp_path):
    proc = liftbench(*crash_scenario(tmp_path, guard=True), "--models", "meso,meso-ltm,lift")
    assert proc.returncode == 0, proc.stderr
    manifest = json.loads((tmp_path / "out" / "crash" / "latest" / "manifest.json").read_text())
    assert manifest["model_facts"]["meso"]["lane_queue_off_for"] == [":B_0_2"]
    assert "meso and meso-ltm run without lane queues" in proc.stderr


def test_a_crashing_model_fails_alone(tmp_path):
    """Unguarded, SUMO's meso dies by SIGSEGV: micro's and lift's results are published,
    the manifest names meso's failure and its kept logs, compare shows meso as failed, and
    the command says so in one line and exits 1."""
    proc = liftbench(*crash_scenario(tmp_path, guard=False), "--models", "micro,meso,lift")
    assert proc.returncode == 1, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and errors[0].startswith("error: model meso") and "signal 11" in errors[0], proc.stderr
    run = (tmp_path / "out" / "crash" / "latest").resolve()
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["models"] == ["micro", "lift"] and list(manifest["failed_models"]) == ["meso"]
    assert manifest["failed_models"]["meso"]["logs"] == "meso.failed" and (run / "meso.failed" / "sumo.log").is_file()
    proc = liftbench("compare", str(run))
    assert proc.returncode == 0 and "note: meso failed in this run, no results" in proc.stderr, proc.stderr
    assert "meso failed in this run" in (next(run.glob("compare-*")) / "network.md").read_text()


def test_models_that_raise_fail_alone(tmp_path):
    """A departure speed SUMO refuses: micro and meso raise (libsumo), lift and lwr, which
    take no departure speed, run; a line per failed model, exit 1."""
    routes = textwrap.dedent("""\
        <routes>
            <vehicle id="a" depart="0"><route edges="in out exit"/></vehicle>
            <vehicle id="b" depart="5" departSpeed="60"><route edges="in out exit"/></vehicle>
        </routes>
    """)
    proc = liftbench(*crash_scenario(tmp_path, guard=True, routes=routes), "--models", "micro,meso,lift,lwr")
    assert proc.returncode == 1, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert [e.split()[2] for e in errors] == ["micro", "meso"] and all("too high" in e for e in errors), errors
    manifest = json.loads((tmp_path / "out" / "crash" / "latest" / "manifest.json").read_text())
    assert manifest["models"] == ["lift", "lwr"] and sorted(manifest["failed_models"]) == ["meso", "micro"]


def readme_block(heading: str) -> str:
    """The first code block under a README heading."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index(heading):]
    return section[section.index("```\n") + 4:section.index("\n```", section.index("```\n") + 4)]


def test_the_readmes_own_network_commands_work_as_written(tmp_path):
    """Exactly the README's commands, in an empty folder, with every installed model: the
    run, compare's densest edges, heat map and network metrics, the report in the run's
    folder and the scenario's index."""
    commands = readme_block("## Your own network")
    assert "liftbench run my.sumocfg" in commands
    bin_dir = Path(sys.executable).parent
    proc = subprocess.run(["bash", "-euo", "pipefail", "-c", commands], cwd=tmp_path, capture_output=True, text=True,
                          env={"PATH": f"{bin_dir}:/usr/bin:/bin", "HOME": str(tmp_path)})
    assert proc.returncode == 0, proc.stderr[-2000:]
    run = (tmp_path / "results" / "my" / "latest").resolve()
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["models"] == list(models.DEFAULT_MODELS) and manifest["kind"] == "sumo"
    assert "edges shown: the 12 of 48 edges with the largest mean micro density" in proc.stdout
    assert "vht_h" in proc.stdout and (run / "compare-300s-t60" / "heatmap.png").is_file()
    page = (run / "report.md").read_text()
    assert "## What to know before reading the numbers" in page and "heat map" in page
    assert "report.md" in (tmp_path / "results" / "my" / "report.md").read_text()


def test_osm_web_wizards_gzipped_extract_is_an_osm_scenario(tmp_path):
    """osmWebWizard, SUMO's own way to fetch a city, names its extract ``osm_bbox.osm.xml.gz``,
    which liftbench called an unknown scenario: it is an OpenStreetMap file, named without
    its suffix, and builds as the plain file does."""
    import gzip

    from lift_bench.scenarios import load_scenario

    target = tmp_path / "osm_bbox.osm.xml.gz"
    target.write_bytes(gzip.compress(OSM.read_bytes()))
    scenario = load_scenario(target)
    assert (scenario.kind, scenario.name) == ("osm", "osm_bbox")
    proc = liftbench("build", str(target), "--out", str(tmp_path / "b"))
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "b" / "osm_bbox.net.xml").is_file()
