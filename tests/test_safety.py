"""Nothing the user owns is ever deleted, and sweeps are as safe as runs: ``clean`` removes
only what liftbench made, a sweep folder has an owner lock, a ``latest`` that is not
liftbench's is left alone, sweeps leave nothing in the temporary folder and nothing on the
terminal but their own lines, an edited ``sweep.json`` is read like options, and what
lift, lwr and uxsim leave out of a vehicle is said."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from lift_bench import staging, store, sweep, sweep_plan

from .conftest import ROOT, edge_table_bytes, liftbench
from .test_osm import crash_scenario

SMALL = ["--models", "lift,meso", "--horizon", "600", "--no-progress"]


def tree(root: Path) -> dict[str, bytes | str]:
    """Every file and link under ``root`` (links not followed): path -> content or target."""
    out = {}
    for path in sorted(root.rglob("*")):
        key = str(path.relative_to(root))
        if path.is_symlink():
            out[key] = "-> " + os.readlink(path)
        elif path.is_file():
            out[key] = path.read_bytes()
    return out


def dead_pid() -> int:
    """The pid of a process that has ended."""
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def leftover(parent: Path, name: str) -> Path:
    """What a killed liftbench process leaves: a folder with its owner record (the owner gone)."""
    folder = staging.make(parent, name)
    record = json.loads((folder / staging.OWNER).read_text())
    (folder / staging.OWNER).write_text(json.dumps({**record, "pid": dead_pid()}))
    (folder / "half-written.xml").write_text("<")
    return folder


# --- clean -------------------------------------------------------------------------------

def test_clean_removes_nothing_it_did_not_make(tmp_path):
    """The issue's command and its neighbours: a user's ``photos/.failed-holiday/``, a
    scenario folder that links elsewhere, a ``.failed-*`` file, a ``.x.partial`` folder of
    the user's: all left as they are, and nothing is reported removed."""
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    (out / "photos" / ".failed-holiday").mkdir(parents=True)
    (out / "photos" / ".failed-holiday" / "img.jpg").write_text("x")
    (out / "corridor").mkdir()
    (out / "corridor" / ".failed-20261217-000000.000-s1").write_text("a file")
    (out / "corridor" / ".20261217-000000.000-s2.partial").mkdir()
    (out / "corridor" / ".20261217-000000.000-s2.partial" / "mine.txt").write_text("mine")
    (elsewhere / ".failed-20261217-000000.000-s3").mkdir(parents=True)
    (elsewhere / ".failed-20261217-000000.000-s3" / "error.log").write_text("not liftbench's")
    leftover(elsewhere, ".20261217-000000.000-s4.partial")
    (out / "linked").symlink_to(elsewhere)
    before, outside = tree(out), tree(elsewhere)
    for args in (["--dry-run"], []):
        proc = liftbench("clean", "--out", str(out), *args)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.splitlines()[-1] in ("0 removed", "0 to remove") and "removed " not in proc.stdout
    assert tree(out) == before and tree(elsewhere) == outside


def test_clean_removes_what_liftbench_left(tmp_path):
    """A failed run (every model crashed: its logs kept as ``.failed-<run-id>``) and a
    killed run's staging folder are listed by ``--dry-run``, then removed and reported; a
    user's file beside them stays."""
    proc = liftbench(*crash_scenario(tmp_path / "crash", guard=False), "--models", "meso")
    assert proc.returncode == 1 and "every model failed" in proc.stderr, proc.stderr
    out = tmp_path / "crash" / "out"
    (failed,) = (out / "crash").glob(".failed-*")
    killed = leftover(out / "crash", ".20261217-000000.000-s9.partial")
    (out / "crash" / "notes.txt").write_text("mine")
    proc = liftbench("clean", "--out", str(out), "--dry-run")
    assert proc.returncode == 0 and f"would remove {failed}" in proc.stdout and f"would remove {killed}" in proc.stdout
    assert failed.is_dir() and killed.is_dir()
    proc = liftbench("clean", "--out", str(out))
    assert proc.returncode == 0 and proc.stdout.splitlines()[-1] == "2 removed", proc.stdout
    assert not failed.exists() and not killed.exists() and (out / "crash" / "notes.txt").read_text() == "mine"


NAMES = st.sampled_from([".failed-20261217-000000.000-s1", ".20261217-000000.000-s2.partial", ".failed-x",
                         ".x.partial", "latest", ".latest.1.tmp", ".compare-300s.1-2.building", "sweeps",
                         ".tasks", ".dask-scratch", "corridor", "photo.jpg", ".lock"])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(layout=st.lists(st.tuples(st.integers(0, 6), NAMES, st.sampled_from(["file", "folder", "link-in", "link-out",
                                                                              "leftover", "marked"])),
                       min_size=1, max_size=25))
@example(layout=[(0, ".failed-20261217-000000.000-s1", "folder"), (1, "sweeps", "link-in"),
                 (1, ".dask-scratch", "marked")])  # a scenario's sweeps linking back into --out
def test_clean_keeps_every_user_file_whatever_the_tree(tmp_path_factory, layout):
    """Random trees under ``--out`` of user files and folders with liftbench's names,
    links inside and outside it, and liftbench's own leftovers: after ``clean`` every user
    file and everything outside ``--out`` is as it was, and every leftover that ``clean``
    reports is gone."""
    base = tmp_path_factory.mktemp("clean")
    out, outside = base / "out", base / "outside"
    (outside / ".failed-20261217-000000.000-s7").mkdir(parents=True)
    (outside / "keep.txt").write_text("outside")
    folders, ours = [out], []
    out.mkdir()
    for parent, name, kind in layout:
        where = folders[parent % len(folders)]
        path = where / name
        if path.exists() or path.is_symlink():
            continue
        if kind == "file":
            path.write_text(f"user {name}")
        elif kind == "folder":
            path.mkdir()
            (path / "user.txt").write_text("user")
            folders.append(path)
        elif kind == "link-in":
            path.symlink_to(folders[0])
        elif kind == "link-out":
            path.symlink_to(outside)
        elif kind == "leftover":
            ours.append(leftover(where, name))
        else:
            path.mkdir()
            staging.mark(path, "a test's mark")
            ours.append(path)
    user = {k: v for k, v in tree(out).items()
            if not any(Path(k).is_relative_to(o.relative_to(out)) for o in ours)}
    outside_before = tree(outside)
    cleaning = store.clean(out)
    after = tree(out)
    assert {k: after.get(k) for k in user} == user
    assert tree(outside) == outside_before
    assert all(not p.exists() for p in cleaning.removed) and set(cleaning.removed) <= set(ours)


# --- latest, and the temporary folder -----------------------------------------------------

def test_a_latest_that_is_not_liftbenchs_is_left_alone(tmp_path):
    """``latest`` a real folder (with a file of the user's), or a link to elsewhere: the run
    completes, ``latest`` is untouched, one warning line says why, no temporary link stays."""
    for kind in ("folder", "link"):
        out = tmp_path / kind
        (out / "corridor").mkdir(parents=True)
        latest = out / "corridor" / store.LATEST
        if kind == "folder":
            latest.mkdir()
            (latest / "mine.txt").write_text("mine")
        else:
            latest.symlink_to(tmp_path)
        proc = liftbench("run", "corridor", "--models", "lift", "--horizon", "120", "--out", str(out), "--no-progress")
        assert proc.returncode == 0, proc.stderr
        (warning,) = [line for line in proc.stderr.splitlines() if line.startswith("warning:")]
        assert f"{latest} " in warning and "left alone" in warning
        assert (latest / "mine.txt").read_text() == "mine" if kind == "folder" else os.readlink(latest) == str(tmp_path)
        runs = [p for p in (out / "corridor").iterdir() if (p / store.MANIFEST).is_file() and not p.is_symlink()]
        assert len(runs) == 1 and not list((out / "corridor").glob(".latest.*"))


def _start_sweep(out: Path, *args: str, env=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "lift_bench", "sweep", *args, "--workers", "2", "--out", str(out),
                             *SMALL], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)


def _resume(folder: Path, env=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "lift_bench", "sweep", "--resume", str(folder), "--workers", "1",
                             "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            env=env)


def test_a_killed_sweep_leaves_nothing_behind_once_resumed(tmp_path):
    """SIGKILL of a sweep (and so of its workers and tasks), then ``--resume``: nothing of
    either is left in the temporary folder (no task pickles, no Dask scratch space, no fork
    server's socket), and the sweep folder holds no scratch either."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    out = tmp_path / "out"
    proc = _start_sweep(out, "corridor", "--seeds", "1-4", env=env)
    deadline = time.monotonic() + 120
    while not list(out.glob(f"corridor/sweeps/*/.*{store.PARTIAL}/.*{store.PARTIAL}")):  # a model runs
        assert time.monotonic() < deadline and proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    proc.kill()
    proc.communicate(timeout=60)
    (folder,) = [p for p in (out / "corridor" / store.SWEEPS).iterdir() if p.name != store.LATEST]
    time.sleep(2)  # the workers end once they see the sweep gone
    resumed = _resume(folder, env=env)
    _, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err
    assert list(tmp.iterdir()) == []
    assert not (folder / store.TASKS).exists() and not (folder / store.DASK_SCRATCH).exists()


def test_ctrl_c_during_a_sweep_is_one_line(tmp_path):
    """Ctrl-C (SIGINT to the sweep's process group, as a terminal sends it): the sweep's
    one line, and nothing of Dask's workers (no traceback, no log)."""
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "lift_bench", "sweep", "corridor", "--seeds", "1-4", "--workers",
                             "2", "--out", str(out), *SMALL], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=ROOT, start_new_session=True)
    deadline = time.monotonic() + 120
    while not list(out.glob(f"corridor/sweeps/*/*/*/{sweep.DONE}")):
        assert time.monotonic() < deadline and proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130
    assert err.strip().splitlines() == [err.strip().splitlines()[0]] and "completed model runs are kept" in err, err


# --- the sweep's lock, and its file read like options -------------------------------------

def test_two_resumes_started_together_one_runs_one_is_refused(tmp_path):
    """Two ``--resume`` of one sweep folder at once: one runs it to the end, the other
    exits 2 in one line naming the process that holds it; the results equal those of a
    sweep that ran through."""
    out = tmp_path / "out"
    plan = sweep_plan.plan_for("corridor", (1, 2), ("paper",), ("lift", "meso"), 600.0)
    folder = sweep.new_sweep(plan, out)
    first, second = _resume(folder), _resume(folder)
    results = [p.communicate(timeout=300) + (p.returncode,) for p in (first, second)]
    codes = sorted(code for _, _, code in results)
    assert codes == [0, 2], results
    (refusal,) = [err for _, err, code in results if code == 2]
    (line,) = refusal.strip().splitlines()
    assert line.startswith(f"error: sweep {folder} is in use by process ") and "wait for it" in line
    states = json.loads((folder / sweep_plan.SWEEP_FILE).read_text())["tasks"]
    assert {v["state"] for v in states.values()} == {"done"}
    assert not list(folder.glob(f"*/.*{store.PARTIAL}")) and not list(folder.glob(f".*{store.PARTIAL}"))
    through = tmp_path / "through"
    proc = _start_sweep(through, "corridor", "--seeds", "1-2")
    assert proc.wait(timeout=300) == 0
    (other,) = [p for p in (through / "corridor" / store.SWEEPS).iterdir() if p.name != store.LATEST]
    for seed in (1, 2):
        name = f"s{seed}-paper"
        assert edge_table_bytes(folder / name) == edge_table_bytes(other / name) != b""
    import psutil

    left = [p for p in psutil.process_iter(["cmdline"]) if str(folder) in " ".join(p.info["cmdline"] or [])]
    assert left == [], left


@pytest.mark.parametrize("edit, says", [
    (lambda d: d["plan"].update(seeds="x"), "plan.seeds: must be a list"),
    (lambda d: d["plan"].update(seeds=[-5]), "plan.seeds[0]: must be in [0, 2147483647]"),
    (lambda d: d["plan"].update(seeds=[1, 1]), "plan.seeds: a value is listed twice"),
    (lambda d: d["plan"].update(models=["nosuch"]), "plan.models[0]: 'nosuch' is not a model"),
    (lambda d: d["plan"].update(horizon=90), "plan.horizon: must be a multiple of 60 s"),
    (lambda d: d["plan"].pop("presets"), "plan.presets: is required"),
    (lambda d: d.update(tasks={"s1-paper/lift": {"state": "weird"}}), "tasks.s1-paper/lift.state: must be one of"),
    (lambda d: d.update(plan=[]), "plan: must be a mapping"),
])
def test_an_edited_sweep_file_is_refused_naming_its_key(tmp_path, edit, says):
    """An edited ``sweep.json``: exit 2, one line naming the file and the key, not a
    command-line option the user never gave; nothing written outside the sweep folder."""
    plan = sweep_plan.plan_for("corridor", (1,), ("paper",), ("lift",), 600.0)
    folder = sweep.new_sweep(plan, tmp_path / "out")
    data = json.loads((folder / sweep_plan.SWEEP_FILE).read_text())
    edit(data)
    (folder / sweep_plan.SWEEP_FILE).write_text(json.dumps(data))
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = subprocess.run([sys.executable, "-m", "lift_bench", "sweep", "--resume", str(folder), "--no-progress"],
                          capture_output=True, text=True, cwd=ROOT, env={**os.environ, "TMPDIR": str(tmp)})
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith(f"error: {folder / sweep_plan.SWEEP_FILE}: ") and says in line and "--seed" not in line, line
    assert list(tmp.iterdir()) == []


# --- what lift, lwr and uxsim leave out of a vehicle ------------------------------------

def test_what_the_engines_leave_out_of_a_vehicle_is_counted_in_the_notes(tmp_path):
    """Stops, a mid-edge departure, a departure speed, an arrival position, a lane index, a
    rerouting device and a spread of desired speeds (SUMO's default type has one): each is
    counted in the run's notes and the manifest; a vehicle that asks for none of them is not."""
    from tests.lift_nets import chain_net

    net = chain_net(tmp_path / "net", [("A", 300.0, 2), ("B", 300.0, 2)])
    (tmp_path / "r.xml").write_text("""<routes>
        <vType id="rr"><param key="has.rerouting.device" value="true"/></vType>
        <vType id="fixed" speedDev="0"/>
        <vehicle id="stops" depart="1"><route edges="A B"/><stop lane="B_0" endPos="200" duration="120"/></vehicle>
        <vehicle id="mid" depart="2" departPos="150" departSpeed="5"><route edges="A B"/></vehicle>
        <vehicle id="early" depart="3" arrivalPos="100" departLane="1"><route edges="A B"/></vehicle>
        <vehicle id="rerouted" depart="4" type="rr"><route edges="A B"/></vehicle>
        <vehicle id="plain" depart="5" type="fixed" departLane="best" departPos="base" departSpeed="max"><route edges="A B"/></vehicle>
    </routes>""")
    (tmp_path / "s.yaml").write_text(f"name: feat\nkind: sumo\nnet: {net}\nroutes: [r.xml]\nhorizon: 600\n")
    proc = liftbench("run", str(tmp_path / "s.yaml"), "--models", "micro,lift,lwr", "--out", str(tmp_path / "out"),
                     "--no-progress")
    assert proc.returncode == 0, proc.stderr
    manifest = json.loads((tmp_path / "out" / "feat" / "latest" / store.MANIFEST).read_text())
    notes = [n for n in manifest["notes"] if "vehicle(s)" in n]
    assert sorted(notes) == sorted([
        "1 vehicle(s) stop on the way (<stop>): lift, lwr and uxsim drive through",
        "1 vehicle(s) depart mid-edge (departPos): lift, lwr and uxsim insert at the edge's upstream end",
        "1 vehicle(s) depart at a given speed: lift, lwr and uxsim insert at free speed",
        "1 vehicle(s) arrive before the edge's end (arrivalPos): lift, lwr and uxsim leave at its end",
        "1 vehicle(s) depart on a given lane: lift, lwr and uxsim pool an edge's lanes",
        "1 vehicle(s) carry a rerouting device: SUMO may change their routes, lift, lwr and uxsim drive the given ones",
        "4 vehicle(s) drive at a desired speed of their own (a speedFactor, drawn for each from its vType's spread, "
        "SUMO's default speedDev 0.1 where it sets none, and written into the scenario): micro, meso and meso-ltm "
        "drive it, slow drivers leading platoons; lwr and uxsim drive every vehicle at the speed limit (lift too "
        "with speed_factors off)",
    ]), notes
    assert all(f"note: {n}" in proc.stderr for n in notes)
    routes = ET.parse(tmp_path / "out" / "feat" / "latest" / "scenario" / "feat.rou.xml").getroot()
    factors = {v.get("id"): v.get("speedFactor") for v in routes.iter("vehicle")}
    assert factors["plain"] is None and all(float(f) != 1.0 for k, f in factors.items() if k != "plain"), factors


def test_an_edge_error_names_the_run_not_its_latest_link(corridor_run, tmp_path):
    """``compare .../latest --edges NOPE``: the line names the run's id, not ``latest``."""
    link = tmp_path / "latest"
    link.symlink_to(corridor_run)
    proc = liftbench("compare", str(link), "--edges", "NOPE")
    assert proc.returncode == 2
    (line,) = proc.stderr.strip().splitlines()
    assert f"is not in run {corridor_run.name} " in line and "run latest" not in line, line
