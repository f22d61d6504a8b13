"""Sweeps on Dask: a local cluster, a scheduler and worker on loopback, interrupted and
killed sweeps resumed, failures recorded; the statistics over seeds."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lift_bench import cli, seed_stats, store, sweep, sweep_plan
from lift_bench.config import with_overrides
from lift_bench.errors import UserError
from lift_bench.scenarios import build, load_scenario

from .conftest import edge_table_bytes

SMALL = ["--models", "lift,meso", "--horizon", "600", "--no-progress"]


def _sweep_folder(out: Path) -> Path:
    (folder,) = [p for p in (out / "corridor" / sweep.SWEEPS).iterdir() if p.name != store.LATEST]
    return folder


def _states(folder: Path) -> dict:
    return {k: v["state"] for k, v in json.loads((folder / sweep_plan.SWEEP_FILE).read_text())["tasks"].items()}


def test_seeds_are_ranges_and_lists():
    assert sweep_plan.parse_seeds("1-3,7") == (1, 2, 3, 7)
    assert sweep_plan.parse_seeds("5") == (5,)
    for bad in ("3-1", "1,1", "x", "1-", "0-5000"):
        with pytest.raises(UserError):
            sweep_plan.parse_seeds(bad)


def test_a_sweep_on_a_local_cluster_gives_the_runs_of_liftbench_run(tmp_path, capsys):
    """Two seeds on a LocalCluster of two workers: ordinary run folders, every task done,
    and the edge series of ``liftbench run`` with the same seed, byte for byte. compare on
    the sweep folder gives the bands and the statistics over seeds."""
    out = tmp_path / "results"
    assert cli.main(["sweep", "corridor", "--seeds", "1-2", "--workers", "2", "--out", str(out), *SMALL]) == 0
    folder = _sweep_folder(out)
    assert set(_states(folder).values()) == {"done"} and len(_states(folder)) == 4
    assert (folder.parent / store.LATEST).resolve() == folder.resolve()
    assert not (out / "corridor" / store.LATEST).exists()  # a sweep leaves the runs' latest alone
    assert cli.main(["run", "corridor", "--seed", "2", "--out", str(tmp_path / "single"), *SMALL]) == 0
    single = tmp_path / "single" / "corridor" / store.LATEST
    assert edge_table_bytes(folder / "s2-paper") == edge_table_bytes(single) != b""
    assert store.read_manifest(folder / "s1-paper")["seed"] == 1

    capsys.readouterr()
    assert cli.main(["compare", str(folder), "--ref", "meso"]) == 0
    assert "2 seeds" in capsys.readouterr().out
    result = folder / "compare-300s-t60-ref-meso"
    assert (result / "density_band.png").stat().st_size > 10_000
    ci = pd.read_csv(result / "metrics_ci.csv")
    rmse = ci[(ci["metric"] == "rmse") & (ci["edge"] == seed_stats.NETWORK)]
    assert set(rmse["series"]) == {"lift", "meso"} and (rmse["seeds"] == 2).all()
    assert rmse.set_index("series").loc["meso", "mean"] == 0  # the reference, against itself
    assert (rmse["ci95_low"] <= rmse["mean"]).all() and (rmse["mean"] <= rmse["ci95_high"]).all()
    assert cli.main(["report", str(folder), "--ref", "meso"]) == 0
    page = (folder / "report.md").read_text()
    assert "2 seeds (1..2)" in page and "compare-300s-t60-ref-meso/density_band.png" in page and "p_wilcoxon" in page
    assert cli.main(["fd", str(folder), "--ref", "meso"]) == 0
    states = pd.read_csv(folder / "fd-60s-ref-meso" / "fd_metrics.csv")
    assert (folder / "fd-60s-ref-meso" / "fd-overlay.png").is_file() and set(states["model"]) == {"meso", "lift"}


def _written(path: Path) -> bool:
    """Whether Dask has written its scheduler file whole (it appears before its content)."""
    try:
        return "address" in json.loads(path.read_text())
    except (OSError, ValueError):
        return False


def test_a_sweep_through_a_dask_scheduler_and_worker_on_loopback(tmp_path):
    """``--scheduler``: the same code against a ``dask scheduler`` and a ``dask worker``
    (its worker processes daemonic, as on a cluster) that the test starts and stops."""
    from distributed import Client

    scheduler_file = tmp_path / "scheduler.json"
    dask = [sys.executable, "-m", "dask"]
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    procs = [subprocess.Popen([*dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(scheduler_file)], **quiet)]
    try:
        deadline = time.monotonic() + 60
        while not _written(scheduler_file) and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen([*dask, "worker", address, "--nthreads", "1", "--nworkers", "2",
                                       "--no-dashboard"], **quiet))
        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=30)
        out = tmp_path / "results"
        assert cli.main(["sweep", "corridor", "--seeds", "3-4", "--scheduler", address, "--out", str(out), *SMALL]) == 0
        folder = _sweep_folder(out)
        assert sorted(p.name for p in folder.glob("s*-paper")) == ["s3-paper", "s4-paper"]
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in procs:
            proc.wait(timeout=30)


def _start_sweep(out: Path, seeds: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "lift_bench", "sweep", "corridor", "--seeds", seeds,
                             "--workers", "2", "--out", str(out), *SMALL],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_done(out: Path, count: int, within: float = 120.0) -> None:
    deadline = time.monotonic() + within
    while len(list(out.glob(f"corridor/sweeps/*/*/*/{sweep.DONE}"))) < count:
        assert time.monotonic() < deadline, "the sweep never completed a model run"
        time.sleep(0.05)


@pytest.fixture(scope="module")
def through(tmp_path_factory) -> Path:
    """A sweep of seeds 1-4 that ran through: what an interrupted and resumed one must equal."""
    out = tmp_path_factory.mktemp("through")
    assert cli.main(["sweep", "corridor", "--seeds", "1-4", "--workers", "2", "--out", str(out), *SMALL]) == 0
    return _sweep_folder(out)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_an_interrupted_sweep_resumes_without_rerunning_what_it_completed(tmp_path, sig, through):
    """Stopped halfway (Ctrl-C, or SIGKILL of the sweep's process), rerun with --resume: it
    runs the rest and nothing it had completed; the results equal those of a sweep that
    ran through; ``latest`` never named the incomplete sweep; no worker outlives it."""
    import psutil

    out = tmp_path / "stopped"
    proc = _start_sweep(out, "1-4")
    _wait_for_done(out, 2)
    family = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    if sig == signal.SIGINT:
        assert proc.returncode == 130 and "completed model runs are kept" in err and "Traceback" not in err
    else:
        assert proc.returncode == -signal.SIGKILL
    folder = _sweep_folder(out)
    assert not (folder.parent / store.LATEST).exists()
    _, alive = psutil.wait_procs(family, timeout=30)
    assert not alive, f"worker processes outlived the stopped sweep: {alive}"
    done_before = {p: p.stat().st_mtime_ns for p in folder.glob(f"*/*/{sweep.DONE}")}
    assert done_before and len(done_before) < 8
    assert cli.main(["sweep", "--resume", str(folder), "--no-progress"]) == 0
    assert set(_states(folder).values()) == {"done"}
    for path, mtime in done_before.items():  # moved into its published pair folder, never rewritten
        moved = folder / path.relative_to(folder).parts[0].removeprefix(".").removesuffix(store.PARTIAL) / \
            path.parent.name / sweep.DONE
        assert moved.stat().st_mtime_ns == mtime
    assert (folder.parent / store.LATEST).resolve() == folder.resolve()
    for seed in range(1, 5):
        name = f"s{seed}-paper"
        assert edge_table_bytes(folder / name) == edge_table_bytes(through / name) != b""


def test_a_failed_task_is_recorded_and_stops_nothing_else(tmp_path, capsys):
    """Seed 2's network is damaged after its build: its two model runs fail with SUMO's
    message, seed 1 completes; a resume after the damage is gone finishes the sweep."""
    out = tmp_path / "results"
    plan = sweep_plan.plan_for("corridor", (1, 2), ("paper",), ("lift", "meso"), 600.0)
    folder = sweep.new_sweep(plan, out)
    damaged = {p.name: p for p in sweep.pairs(plan, folder)}["s2-paper"]
    sc = with_overrides(load_scenario("corridor"), 2, 600.0)
    built = build(sc, damaged.partial / "scenario")
    built.net.write_text("<net>")
    assert cli.main(["sweep", "--resume", str(folder), "--no-progress"]) == 1
    err = capsys.readouterr().err
    states = json.loads((folder / sweep_plan.SWEEP_FILE).read_text())["tasks"]
    assert {k: v["state"] for k, v in states.items()} == {
        "s1-paper/lift": "done", "s1-paper/meso": "done", "s2-paper/lift": "failed", "s2-paper/meso": "failed"}
    assert "failed: s2-paper/meso" in err and "--resume" in err
    assert (folder / "s1-paper" / store.MANIFEST).is_file() and not (folder / "s2-paper").exists()
    assert not (folder.parent / store.LATEST).exists()
    shutil.rmtree(damaged.partial / "scenario")
    assert cli.main(["sweep", "--resume", str(folder), "--no-progress"]) == 0
    assert (folder / "s2-paper" / store.MANIFEST).is_file()


def test_a_resumed_sweep_refuses_a_changed_scenario(tmp_path):
    scenario = tmp_path / "mine.yaml"
    shutil.copy(Path(sweep_plan.scenario_file("corridor")), scenario)
    plan = sweep_plan.plan_for(str(scenario), (1,), ("paper",), ("lift",), 600.0)
    folder = sweep.new_sweep(plan, tmp_path / "results")
    scenario.write_text(scenario.read_text() + "\n# edited\n")
    with pytest.raises(UserError, match="changed"):
        sweep.execute(folder, None, 1)


# --- statistics over seeds ----------------------------------------------------------------


def test_confidence_interval_is_students_t_over_seeds():
    per_seed = pd.DataFrame({"series": "lift", "edge": "L1", "seed": range(5), "rmse": [1.0, 2.0, 3.0, 4.0, 5.0],
                             "mae": 0.0, "bias": 0.0, "peak": 0.0, "congested_min": 0.0})
    row = seed_stats.summary(per_seed).query("metric == 'rmse'").iloc[0]
    half = 2.7764451051977987 * np.std([1, 2, 3, 4, 5], ddof=1) / np.sqrt(5)  # t(0.975, 4)
    assert row["mean"] == 3.0 and row["ci95_low"] == pytest.approx(3 - half) and row["ci95_high"] == pytest.approx(3 + half)


def test_pairwise_share_and_wilcoxon_on_paired_seeds():
    a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]
    b = [x + 1.0 + 0.1 * i for i, x in enumerate(a)]  # a lower on every seed
    per_seed = pd.DataFrame({"series": ["a"] * 8 + ["b"] * 8, "edge": "L1", "seed": list(range(8)) * 2, "rmse": a + b})
    row = seed_stats.pairwise(per_seed, ["a", "b"]).iloc[0]
    assert row["a_better_share"] == 1.0 and row["seeds"] == 8
    assert row["p_wilcoxon"] == pytest.approx(2 / 2**8)  # exact: all 8 signs negative, two-sided
    same = per_seed.assign(rmse=a + a)
    assert np.isnan(seed_stats.pairwise(same, ["a", "b"]).iloc[0]["p_wilcoxon"])


def test_bands_are_percentiles_over_seeds():
    aggs = pd.DataFrame({"series": "lift", "edge": "L1", "begin": 0.0, "end": 300.0, "seed": range(21),
                         "density": np.arange(21, dtype=float)})
    row = seed_stats.density_bands(aggs).iloc[0]
    assert (row["mean"], row["low"], row["high"], row["seeds"]) == (10.0, 1.0, 19.0, 21)


def test_network_errors_cover_every_cell():
    agg = pd.DataFrame({"model": ["micro", "lift"] * 2, "edge": ["A", "A", "B", "B"], "begin": 0.0,
                        "density": [10.0, 13.0, 20.0, 16.0]})
    lift = seed_stats.network_errors(agg, "micro").set_index("model").loc["lift"]
    assert lift["rmse"] == pytest.approx(np.sqrt((9 + 16) / 2)) and lift["bias"] == pytest.approx(-0.5)


@pytest.mark.parametrize("args, says", [
    (["sweep", "corridor", "--seeds", "9-1"], "--seeds 9-1: range 9-1 runs backwards"),
    (["sweep", "corridor", "--seeds", "1,x"], "--seeds 1,x: expected seeds like"),
    (["sweep", "corridor", "--params", "paper,nosuch"], "nosuch"),
    (["sweep", "corridor", "--models", "lift,warp"], "unknown model 'warp'"),
    (["sweep", "--resume", "."], "not a sweep folder"),
    (["sweep", "corridor", "--resume", "."], "give the sweep folder only"),
    (["sweep"], "a scenario is needed"),
])
def test_bad_sweep_input_is_one_line_and_exit_2_before_anything_is_written(tmp_path, monkeypatch, capsys, args, says):
    monkeypatch.chdir(tmp_path)
    assert cli.main([*args, "--out", str(tmp_path / "results")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and says in err[0], err
    assert not (tmp_path / "results").exists()
