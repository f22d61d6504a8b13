"""Shared fixtures: real SUMO runs on shortened horizons, done once per test session."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def liftbench(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run the real CLI in a subprocess (worker processes and exit codes as a user sees them)."""
    return subprocess.run(
        [sys.executable, "-m", "lift_bench", *args], capture_output=True, text=True, cwd=cwd or ROOT
    )


def liftbench_here(capsys, *args: str) -> subprocess.CompletedProcess:
    """The CLI in this process (``cli.main``), for input it must refuse before anything runs:
    the same exit code and lines as ``liftbench`` gives, without a subprocess's interpreter
    start and imports (2 s each); the real subprocess is exercised by the other tests."""
    from lift_bench import cli

    capsys.readouterr()
    code = cli.main(list(args))
    out = capsys.readouterr()
    return subprocess.CompletedProcess(["liftbench", *args], code, out.out, out.err)


def mutate(path: str, value):
    """A function that sets a dotted key (``layout.edges.0.lanes``: list indices as numbers)
    of a parsed YAML structure in place, and returns the structure."""

    def apply(d):
        *parents, last = path.split(".")
        node = d
        for p in parents:
            node = node[int(p)] if isinstance(node, list) else node[p]
        if isinstance(node, list):
            node[int(last)] = value
        else:
            node[last] = value
        return d

    return apply


def edge_table_bytes(run: Path) -> bytes:
    """The bytes of a run's stored edge table, every model's partition in turn."""
    return b"".join(p.read_bytes() for p in sorted(Path(run).glob("edges/model=*/part-0.parquet")))


def short_run(scenario: str, out: Path, horizon: int = 900, xml: bool = False) -> Path:
    """Every model on ``scenario`` for ``horizon`` seconds (with ``xml``, SUMO's edgedata.xml
    beside the Parquet); the completed run folder."""
    proc = liftbench("run", scenario, "--horizon", str(horizon), "--out", str(out), "--no-progress",
                     *(["--xml"] if xml else []))
    assert proc.returncode == 0, proc.stderr
    return (out / scenario / "latest").resolve()


@pytest.fixture(scope="session")
def corridor_run(tmp_path_factory) -> Path:
    return short_run("corridor", tmp_path_factory.mktemp("results"), xml=True)


@pytest.fixture(scope="session")
def lanedrop_run(tmp_path_factory) -> Path:
    return short_run("lanedrop", tmp_path_factory.mktemp("results"), xml=True)


def pytest_configure(config):
    """A pytest-xdist worker ignores SIGINT, and an ignored signal stays ignored in every
    process it starts: the liftbench runs that tests interrupt would never see their Ctrl-C.
    Give them a terminal's default."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


SHARED_RUNS = ("corridor_run", "lanedrop_run")  # the session's runs, made once per worker that uses one


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``--dist loadgroup``), the tests that use one of the session's runs
    go to one worker, and so do the tests that share a module-scoped fixture (a model run, a
    built network), so that each is made once (a session fixture is made in every worker
    that asks for it); every other test goes wherever a worker is free."""
    for item in items:
        shared = [name for name in SHARED_RUNS if name in getattr(item, "fixturenames", ())]
        defs = getattr(item, "_fixtureinfo", None)
        if shared:
            item.add_marker(pytest.mark.xdist_group(shared[0]))
        elif defs is not None and any(d[-1].scope == "module" for d in defs.name2fixturedefs.values()):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))
