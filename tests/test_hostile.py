"""Hostile input and faults: every case a clear one-line answer, no traceback, no hang, nothing
written outside --out, nothing left that looks complete; generated inputs for the config
readers, the options and the result readers; signals sent to real runs."""

from __future__ import annotations

import copy
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lift_bench import cli, config, store
from lift_bench.errors import UserError
from lift_bench.edge_table import CSV, DIRECTORY, export_csv
from lift_bench.evaluate import Run, read_trips
from lift_bench.presets import load_preset
from lift_bench.runner import make_request
from lift_bench.scenarios import load_scenario

from .conftest import ROOT
from .hostile_cases import CASES, CORRIDOR, GRID, LANEDROP, PAPER, looks_complete, outside_out, prepare

GENERATED = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_hostile_case(case, tmp_path, monkeypatch, capsys, corridor_run):
    folder = tmp_path / "case"
    args = prepare(case, folder, corridor_run)
    before = set(folder.rglob("*"))
    monkeypatch.chdir(folder)
    code = cli.main(args)
    err = capsys.readouterr().err
    assert code == case.exit, err
    assert "Traceback" not in err
    if case.exit:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and case.says in lines[0], err
        assert looks_complete(folder) == []
    assert outside_out(folder, before) == []


# --- generated input ------------------------------------------------------------------

HOSTILE_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e-12, 1e300, "", "..", "../x", "a b", 'E1" x="y', "&<>", "\x00", "é", [], {}, [[1]]]),
    st.text(max_size=12), st.lists(st.floats(allow_nan=True), max_size=3),
)


def leaves(data, prefix=()):
    """Every key path in a nested YAML structure."""
    if isinstance(data, dict):
        for k, v in data.items():
            yield prefix + (k,)
            yield from leaves(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield prefix + (i,)
            yield from leaves(v, prefix + (i,))


def with_value(data, path, value):
    data = copy.deepcopy(data)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


SCENARIO_PATHS = [(base, path) for base in (CORRIDOR, LANEDROP, GRID) for path in leaves(base)]


@GENERATED
@given(where=st.sampled_from(SCENARIO_PATHS), value=HOSTILE_VALUES, horizon=st.none() | st.floats(),
       seed=st.none() | st.integers(-(2**40), 2**40))
def test_any_scenario_value_loads_or_is_a_config_error(where, value, horizon, seed):
    base, path = where
    with tempfile.TemporaryDirectory() as tmp:
        file = Path(tmp) / "s.yaml"
        file.write_text(yaml.safe_dump(with_value(base, path, value)))
        try:
            sc = config.with_overrides(load_scenario(file), seed, horizon)
        except config.ConfigError as exc:
            assert str(exc).startswith("s.yaml: ") or str(exc).startswith("--"), exc
            return
    assert 0 < sc.horizon <= config.MAX_HORIZON and 0 <= sc.seed <= config.MAX_SEED
    assert store.confined(Path(tmp), sc.name).parent == Path(tmp)


@GENERATED
@given(path=st.sampled_from(list(leaves(PAPER))), value=HOSTILE_VALUES)
def test_any_preset_value_loads_or_is_a_config_error(path, value):
    with tempfile.TemporaryDirectory() as tmp:
        file = Path(tmp) / "p.yaml"
        file.write_text(yaml.safe_dump(with_value(PAPER, path, value)))
        try:
            params = load_preset(file).for_scenario("corridor", "corridor")
        except config.ConfigError as exc:
            assert str(exc).startswith("p.yaml: "), exc
            return
    numbers = [v for section in (params.micro, params.meso, params.lift, params.lwr)
               for v in vars(section).values() if isinstance(v, float)]
    assert all(math.isfinite(v) for v in numbers)


OPTION_TEXT = st.one_of(st.text(max_size=10), st.sampled_from(["lift", "micro,lift", ",", "lift,lift", "LIFT"]))


@GENERATED
@given(horizon=st.none() | st.floats(), seed=st.none() | st.integers(-(2**40), 2**40),
       models=st.none() | st.lists(OPTION_TEXT, max_size=3), sigma=st.none() | st.floats(),
       out=st.sampled_from(["out", "a,b", "x y", "é"]))
def test_any_run_options_give_a_request_or_a_user_error(horizon, seed, models, sigma, out):
    with tempfile.TemporaryDirectory() as tmp:
        try:
            request = make_request("corridor", models, horizon, seed, "paper", Path(tmp) / out, sigma)
        except UserError:
            return
    assert request.horizon % 60 == 0 and 0 < request.horizon <= config.MAX_HORIZON
    assert "," not in str(request.out_root)


def _mangle_csv(text: str, data) -> str:
    lines = text.splitlines()
    how = data.draw(st.sampled_from(["truncate", "duplicate", "delete", "cell", "header"]))
    i = data.draw(st.integers(1, len(lines) - 1))
    if how == "truncate":
        return text[: data.draw(st.integers(0, len(text)))]
    if how == "duplicate":
        return "\n".join(lines[: i + 1] + [lines[i]] + lines[i + 1:]) + "\n"
    if how == "delete":
        return "\n".join(lines[:i] + lines[i + 1:]) + "\n"
    cells = lines[0 if how == "header" else i].split(",")
    cells[data.draw(st.integers(0, len(cells) - 1))] = data.draw(
        st.sampled_from(["", "-1", "nan", "inf", "x", "1e308", "0", "L1", "lift", '"a,b"']))
    lines[0 if how == "header" else i] = ",".join(cells)
    return "\n".join(lines) + "\n"


@GENERATED
@given(data=st.data())
def test_a_mangled_table_is_an_error_or_unchanged(corridor_run, data):
    """An older run's edges.csv, with its checksum in the manifest as such runs have it."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        text = export_csv(Run.load(corridor_run).edge_store, folder / CSV).read_text()
        manifest = json.loads((corridor_run / store.MANIFEST).read_text())
        manifest["checksums"] = {CSV: store.file_sha256(folder / CSV)}
        (folder / store.MANIFEST).write_text(json.dumps(manifest))
        original = Run.load(folder).table
        (folder / CSV).write_text(_mangle_csv(text, data))
        try:
            table = Run.load(folder).table
        except UserError:
            return
    assert table.equals(original)


@GENERATED
@given(cut=st.floats(0, 1), drop=st.integers(0, 200))
def test_a_mangled_tripinfo_is_an_error_or_unchanged(corridor_run, cut, drop):
    run = Run.load(corridor_run)
    original = read_trips(run, ["lift"])
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        shutil.copytree(corridor_run / DIRECTORY, folder / DIRECTORY)
        for name in (store.MANIFEST, "scenario/departures.csv", "lift/tripinfo.xml"):
            (folder / name).parent.mkdir(exist_ok=True)
            shutil.copy(corridor_run / name, folder / name)
        trips = folder / "lift" / "tripinfo.xml"
        lines = trips.read_text().splitlines()
        text = "\n".join(lines[:drop] + lines[drop + 1:])
        trips.write_text(text[: int(cut * len(text))] if cut < 1 else text)
        try:
            got = read_trips(Run.load(folder), ["lift"])
        except UserError:
            return
    assert got.equals(original)


# --- signals and concurrent runs ------------------------------------------------------


def _processes() -> dict[int, tuple[int, bytes]]:
    """Every process: pid -> (parent pid, command line)."""
    found = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parent = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            found[int(stat.parent.name)] = (parent, (stat.parent / "cmdline").read_bytes())
        except (OSError, ValueError, IndexError):
            continue
    return found


def _servers(pid: int, processes: dict | None = None) -> set[int]:
    """Process ``pid``'s fork server (among ``processes``, else every process now)."""
    processes = _processes() if processes is None else processes
    return {p for p, (parent, cmd) in processes.items() if parent == pid and b"forkserver" in cmd}


def _children(pid: int) -> set[int]:
    """The model workers of process ``pid``: forked by its fork server (the server's
    children), or spawned by it; not multiprocessing's resource tracker."""
    processes = _processes()
    servers = _servers(pid, processes)
    return {p for p, (parent, cmd) in processes.items()
            if parent in servers or (parent == pid and b"spawn_main" in cmd)}


def _alive(pids) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.add(pid)
    return alive


def _start_run(out: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "lift_bench", "run", *args, "--out", str(out), "--no-progress"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_workers(proc: subprocess.Popen, out: Path, count: int) -> set[int]:
    """Wait until the run has a .partial folder and ``count`` worker processes."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        workers = _children(proc.pid)
        if list(out.glob("*/.*.partial/*/console.log")) and len(workers) >= count:
            return workers
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.1)
    raise AssertionError("the run never started its workers")


def _gone(pids, within: float = 10.0) -> bool:
    deadline = time.monotonic() + within
    while _alive(pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return not _alive(pids)


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds worker processes through /proc")
@pytest.mark.parametrize("sig,code,word", [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")])
def test_a_signal_stops_a_run_cleanly(tmp_path, sig, code, word):
    proc = _start_run(tmp_path, "grid", "--models", "micro,lift")
    workers = _wait_for_workers(proc, tmp_path, 2)
    servers = _servers(proc.pid)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code and err.strip().splitlines() == [f"{word}: stopped, nothing of it kept"], err
    assert _gone(workers | servers)
    assert [p.name for p in tmp_path.glob("*/.*")] in ([], [".lock"])
    assert list(tmp_path.glob("*/*/manifest.json")) == []


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds worker processes through /proc")
def test_sigkill_leaves_no_process_and_the_next_run_cleans_up(tmp_path):
    first = _start_run(tmp_path, "corridor", "--models", "micro,lift")
    assert first.wait(timeout=120) == 0
    latest = (tmp_path / "corridor" / "latest").resolve()
    proc = _start_run(tmp_path, "grid", "--models", "micro,lift")
    workers = _wait_for_workers(proc, tmp_path, 2)
    servers = _servers(proc.pid)
    proc.kill()
    proc.communicate(timeout=30)
    assert _gone(workers | servers), "workers outlived their killed parent"
    assert list(tmp_path.glob("grid/.*.partial"))
    nxt = _start_run(tmp_path, "corridor", "--models", "lift", "--horizon", "120")
    assert nxt.wait(timeout=120) == 0, nxt.communicate()
    assert list(tmp_path.glob("*/.*.partial")) == []
    assert (tmp_path / "corridor" / "latest").resolve() != latest
    assert (tmp_path / "corridor" / "latest" / store.MANIFEST).is_file()


def _worker_of(workers, model: str, within: float = 30.0) -> int:
    """The worker running ``model``: the one whose output goes to ``<model>/console.log``
    (a worker sends it there once it has started its model: on a busy machine, a while after
    the process exists)."""
    deadline = time.monotonic() + within
    while True:
        for pid in workers:
            try:
                if os.readlink(f"/proc/{pid}/fd/1").endswith(f"/{model}/console.log"):
                    return pid
            except OSError:
                continue
        if time.monotonic() > deadline:
            raise AssertionError(f"no worker runs {model}")
        time.sleep(0.1)


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds worker processes through /proc")
def test_a_worker_killed_fails_its_model_only(tmp_path):
    """SIGKILL to micro's worker: lift's results are published as a run, the manifest names
    micro's failure and where its logs are, one line says so, exit 1; no process is left."""
    proc = _start_run(tmp_path, "grid", "--models", "micro,lift")
    workers = _wait_for_workers(proc, tmp_path, 2)
    os.kill(_worker_of(workers, "micro"), signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    (line,) = err.strip().splitlines()[-1:]
    assert line.startswith("error: model micro") and "died (killed by signal 9) without a result" in line, err
    assert not any(ln.startswith("error:") for ln in err.strip().splitlines()[:-1]), err
    run = (tmp_path / "grid" / "latest").resolve()
    manifest = json.loads((run / store.MANIFEST).read_text())
    assert manifest["models"] == ["lift"] and "killed by signal 9" in manifest["failed_models"]["micro"]["error"]
    assert (run / "micro.failed" / "console.log").is_file() and (run / "lift" / "tripinfo.xml").is_file()
    assert _gone(workers) and not list(tmp_path.glob("grid/.*.partial"))


def test_runs_started_together_both_complete_and_latest_is_the_newest(tmp_path):
    slow = _start_run(tmp_path, "corridor", "--horizon", "3600")
    time.sleep(1.5)
    fast = [_start_run(tmp_path, "corridor", "--models", "lift", "--horizon", "120") for _ in range(2)]
    for proc in (slow, *fast):
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    runs = sorted(p.name for p in (tmp_path / "corridor").iterdir() if (p / store.MANIFEST).is_file()
                  and not p.is_symlink())
    assert len(runs) == 3
    newest = max(runs, key=store.start_key)
    assert os.readlink(tmp_path / "corridor" / "latest") == newest


FORK_SERVER_SCRIPT = """\
import glob, os, sys
from lift_bench import workers
if __name__ == "__main__":
    assert workers.in_fresh_process(os.getpid) != os.getpid()
    print(len(glob.glob(os.path.join(os.environ["XDG_CACHE_HOME"], "liftbench/processes/s*/pymp-*/listener-*"))))
    sys.stdout.flush()
    if sys.argv[1] == "kill":
        os.kill(os.getpid(), 9)
"""


def test_the_fork_server_listens_in_the_users_cache_and_leaves_nothing(tmp_path):
    """While a command runs, the workers' fork server listens in <cache>/liftbench/processes,
    not in the temporary folder; a normal exit removes its folder, a SIGKILLed command's
    is removed by the next command."""
    script = tmp_path / "forks.py"
    script.write_text(FORK_SERVER_SCRIPT)
    cache = Path(tempfile.mkdtemp(prefix="lb", dir="/tmp"))  # short: a socket's path has at most 107 bytes
    try:
        env = {**os.environ, "XDG_CACHE_HOME": str(cache), "TMPDIR": str(tmp_path / "tmp"),
               "PYTHONPATH": str(ROOT)}
        (tmp_path / "tmp").mkdir()
        processes = cache / "liftbench" / "processes"
        run = lambda how: subprocess.run([sys.executable, str(script), how], capture_output=True, text=True,  # noqa: E731
                                         env=env, cwd=tmp_path)
        done = run("exit")
        assert done.returncode == 0 and done.stdout.split() == ["1"], done.stderr
        assert list(processes.iterdir()) == []
        killed = run("kill")
        assert killed.returncode == -9 and killed.stdout.split() == ["1"], killed.stderr
        (left,) = processes.iterdir()
        time.sleep(1)  # its server and worker end once they see it gone
        assert run("exit").returncode == 0 and not left.exists() and list(processes.iterdir()) == []
        assert list((tmp_path / "tmp").iterdir()) == []
    finally:
        shutil.rmtree(cache)
