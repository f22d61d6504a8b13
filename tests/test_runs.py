"""SUMO model runs end to end (short horizons) and the results store they fill."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pandas as pd
import pytest

from lift_bench import measures, store
from lift_bench.evaluate import Run
from lift_bench.models import DEFAULT_MODELS, MODELS

from .conftest import edge_table_bytes, liftbench, short_run

SUMO_MODELS = ["micro", "meso", "meso-ltm"]
ALL_MODELS = [*SUMO_MODELS, "lift", "lwr", *(["uxsim"] if "uxsim" in MODELS else [])]  # uxsim: the peers extra


def raw_edge_attributes(edgedata: Path) -> pd.DataFrame:
    rows = []
    for interval in ET.parse(edgedata).getroot().iter("interval"):
        for edge in interval.iter("edge"):
            rows.append({"begin": float(interval.get("begin")), "edge": edge.get("id"),
                         **{k: float(v) for k, v in edge.attrib.items() if k != "id"}})
    return pd.DataFrame(rows).fillna({"sampledSeconds": 0.0, "speed": 0.0, "density": 0.0})


def test_run_writes_a_complete_store(corridor_run):
    manifest = json.loads((corridor_run / "manifest.json").read_text())
    assert manifest["scenario"] == "corridor"
    assert manifest["horizon_s"] == 900
    assert manifest["seed"] == 42
    assert manifest["preset"] == "paper"
    assert manifest["models"] == list(DEFAULT_MODELS) == ALL_MODELS  # micro-twin only when named
    assert manifest["versions"]["eclipse-sumo"].startswith("1.28")
    for model in ALL_MODELS:
        assert manifest["model_stats"][model]["wall_time_s"] > 0
        logs = ("sumo.log",) if model in SUMO_MODELS else ()
        for name in ("edgedata.xml", "tripinfo.xml", *logs):
            assert (corridor_run / model / name).stat().st_size > 0, (model, name)
    assert (corridor_run / "scenario" / "corridor.net.xml").is_file()
    assert not list(corridor_run.parent.glob(".*.partial"))


def test_table_is_tidy_and_complete(corridor_run):
    table = Run.load(corridor_run).table
    assert list(table.columns) == measures.COLUMNS
    assert not table.isna().any().any()
    edges = {"L0", "L1", "L2", "L3", "L4", "L5", "L6", "M"}
    for model in ALL_MODELS:
        sub = table[table["model"] == model]
        assert set(sub["edge"]) == edges
        assert len(sub) == len(edges) * 15  # 900 s in 60 s intervals, empty ones included
        assert sub.groupby("edge")["density"].sum().gt(0).all(), model


@pytest.mark.parametrize("model", ALL_MODELS)
def test_density_is_sampled_seconds_over_period_and_length(corridor_run, model):
    raw = raw_edge_attributes(corridor_run / model / "edgedata.xml")
    table = Run.load(corridor_run).table
    sub = table[table["model"] == model].merge(raw, on=["edge", "begin"], suffixes=("", "_sumo"))
    assert len(sub) > 0
    expected = sub["sampledSeconds"] / (60.0 * sub["length"]) * 1000.0
    assert sub["density"].to_numpy() == pytest.approx(expected.to_numpy(), abs=1e-3)
    if model != "micro":  # meso, lift and lwr report the same number as their own density
        assert sub["density"].to_numpy() == pytest.approx(sub["density_sumo"].to_numpy(), abs=0.01)
    flow = sub["speed_sumo"] * sub["sampledSeconds"] / (60.0 * sub["length"]) * 3600.0
    assert sub["flow"].to_numpy() == pytest.approx(flow.to_numpy(), rel=1e-4, abs=1e-3)


def test_same_seed_same_results(corridor_run, tmp_path):
    again = short_run("corridor", tmp_path)
    assert edge_table_bytes(again) == edge_table_bytes(corridor_run) != b""
    for name in ("corridor.net.xml", "corridor.rou.xml", "departures.csv"):
        assert (again / "scenario" / name).read_bytes() == (corridor_run / "scenario" / name).read_bytes()


def test_lanedrop_runs_every_model(lanedrop_run):
    table = Run.load(lanedrop_run).table
    for model in ALL_MODELS:
        sub = table[table["model"] == model]
        assert set(sub["edge"]) == {"E0", "E1", "E2", "B", "X"}
        assert sub.groupby("edge")["flow"].sum().gt(0).all(), model
        assert (sub[sub["edge"] == "E0"]["lanes"] == 2).all()


def test_model_subset_and_seed(tmp_path):
    proc = liftbench("run", "lanedrop", "--models", "meso", "--horizon", "120", "--seed", "3",
                     "--out", str(tmp_path), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    run = (tmp_path / "lanedrop" / "latest").resolve()
    assert json.loads((run / "manifest.json").read_text())["models"] == ["meso"]
    assert json.loads((run / "manifest.json").read_text())["seed"] == 3
    assert set(Run.load(run).table["model"]) == {"meso"}
    assert not (run / "micro").exists()


def test_failed_run_leaves_nothing_that_looks_complete(tmp_path):
    from lift_bench.errors import ModelRunError, UserError

    with store.staged_run(tmp_path, "corridor", "first") as ok:
        (ok.staging / "manifest.json").write_text("{}")
    with pytest.raises(ModelRunError, match=r"RuntimeError: model crashed \(logs kept in .*\.failed-second\)"):
        with store.staged_run(tmp_path, "corridor", "second") as failed:
            (failed.staging / "edges.csv").write_text("half")
            raise RuntimeError("model crashed")
    with pytest.raises(UserError):
        with store.staged_run(tmp_path, "corridor", "third"):
            raise UserError("bad input: nothing to keep")
    folder = tmp_path / "corridor"
    assert sorted(p.name for p in folder.iterdir() if p.name != ".lock") == [".failed-second", "first", "latest"]
    assert (folder / "latest").resolve().name == "first"
    assert "RuntimeError: model crashed" in (folder / ".failed-second" / store.ERROR_LOG).read_text()
    assert [p.name for p in store.clean(tmp_path).removed] == [".failed-second"]


def test_resolve_run_errors(tmp_path):
    from lift_bench.errors import UserError

    with pytest.raises(UserError, match="no completed run for scenario 'corridor'"):
        store.resolve_run("corridor", tmp_path)
    with pytest.raises(UserError, match="no completed run under"):
        store.resolve_run(None, tmp_path)


def test_without_a_target_the_newest_run_of_any_scenario_is_read(tmp_path):
    """A bare ``liftbench fd`` after ``liftbench run corridor`` reads that run, whatever
    the scenario."""
    for scenario, run_id in (("lanedrop", "20261214-080000.000-s42"), ("corridor", "20261214-090000.000-s42")):
        folder = tmp_path / scenario / run_id
        folder.mkdir(parents=True)
        (folder / store.MANIFEST).write_text("{}")
        (tmp_path / scenario / store.LATEST).symlink_to(run_id)
    assert store.resolve_run(None, tmp_path) == (tmp_path / "corridor" / "20261214-090000.000-s42").resolve()


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory) -> Path:
    return short_run("grid", tmp_path_factory.mktemp("results"), horizon=600, xml=True)


@pytest.mark.parametrize("which", ["corridor_run", "lanedrop_run", "grid_run"])
def test_the_parquet_store_holds_the_measures_of_sumos_xml(which, request):
    """Every model's edge measures in the run's Parquet table equal, within the XML's
    rounding, the table the XML path builds (each model's SUMO-schema edgedata.xml, written
    beside the Parquet by ``run --xml``, read as runs before the Parquet store were read)."""
    from lift_bench import edgedata
    from lift_bench.models import BASE_PERIOD, EDGEDATA, EDGEDATA_XML

    run_dir = request.getfixturevalue(which)
    run = Run.load(run_dir)
    geometry = measures.edge_geometry(run.net)
    horizon = run.manifest["horizon_s"]
    for model in run.manifest["models"]:
        stored = run.edge_store.read([model]).sort_values(["edge", "begin"]).reset_index(drop=True)
        from_xml = measures.edge_series(edgedata.read(run_dir / model / EDGEDATA_XML), geometry, model, BASE_PERIOD,
                                        horizon).sort_values(["edge", "begin"]).reset_index(drop=True)
        parquet = measures.edge_series(edgedata.read(run_dir / model / EDGEDATA), geometry, model, BASE_PERIOD,
                                       horizon).sort_values(["edge", "begin"]).reset_index(drop=True)
        assert len(stored) == len(from_xml) > 0 and list(stored["edge"]) == list(from_xml["edge"]), model
        for column in ("density", "flow", "speed", "sampled_seconds", "distance", "entered", "left"):
            # the XML's 4 decimals of speed: 0.003 veh/h of flow on a nearly empty edge
            assert stored[column].to_numpy() == pytest.approx(from_xml[column].to_numpy(), rel=1e-4, abs=1e-2), \
                (model, column)
            assert stored[column].to_numpy() == pytest.approx(parquet[column].to_numpy(), rel=1e-12), (model, column)
