"""Hostile inputs and damaged results, each with the exit code and the words of the one
line liftbench must answer with. ``test_hostile`` runs them all; run this file to print
the table of cases and the first line each one gives (with a 60 s timeout per case):

    python tests/hostile_cases.py
"""

from __future__ import annotations

import copy
import json
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import yaml

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run as a script
    sys.path.insert(0, str(ROOT))

from tests.conftest import mutate  # noqa: E402
CORRIDOR = yaml.safe_load((ROOT / "scenarios" / "corridor.yaml").read_text())
LANEDROP = yaml.safe_load((ROOT / "scenarios" / "lanedrop.yaml").read_text())
GRID = yaml.safe_load((ROOT / "scenarios" / "grid.yaml").read_text())
PAPER = yaml.safe_load((ROOT / "configs" / "paper.yaml").read_text())
RUN = "run"  # a case's folder name for a copy of a completed run
CSV = "edges.csv"  # the edge table of runs made before the Parquet store
LIFT_PART = "edges/model=lift/part-0.parquet"


@dataclass(frozen=True)
class Case:
    name: str
    setup: Callable[[Path], list[str]]  # writes the case's files into a folder, returns the arguments
    exit: int
    says: str  # words the first line of stderr must hold
    needs_run: bool = False  # the folder gets a copy of a completed run as ``run/``


def scenario(base: dict, change: Callable[[dict], None], *args: str, name: str = "hostile") -> Callable:
    """A scenario YAML from ``base`` changed by ``change``, then ``liftbench run`` on it."""

    def setup(folder: Path) -> list[str]:
        data = copy.deepcopy(base)
        data["name"] = name
        change(data)
        (folder / "s.yaml").write_text(yaml.safe_dump(data))
        return ["run", "s.yaml", "--models", "lift", "--horizon", "600", "--out", "out", "--no-progress", *args]

    return setup


def text(content: bytes, *args: str) -> Callable:
    """A scenario file with these raw bytes."""

    def setup(folder: Path) -> list[str]:
        (folder / "s.yaml").write_bytes(content)
        return ["run", "s.yaml", "--horizon", "600", "--out", "out", "--no-progress", *args]

    return setup


def preset(change: Callable[[dict], None]) -> Callable:
    def setup(folder: Path) -> list[str]:
        data = copy.deepcopy(PAPER)
        change(data["corridor"])
        (folder / "p.yaml").write_text(yaml.safe_dump(data))
        return ["run", "corridor", "--params", "p.yaml", "--horizon", "600", "--out", "out", "--no-progress"]

    return setup


def cli(*args: str) -> Callable:
    return lambda folder: list(args)


def damaged_bytes(file: str, damage, cmd: str = "compare") -> Callable:
    """``cmd`` on a copy of a completed run whose binary ``file`` was damaged (None: removed)."""

    def setup(folder: Path) -> list[str]:
        path = folder / RUN / file
        if damage is None:
            path.unlink()
        else:
            path.write_bytes(damage(path.read_bytes()))
        return [cmd, RUN]

    return setup


def as_older_run(run: Path) -> None:
    """Make a run folder one of before the Parquet store: its edge table as ``edges.csv``
    with that file's checksum in the manifest, and no ``edges/``."""
    from lift_bench import store
    from lift_bench.edge_table import DIRECTORY, EdgeTable, export_csv

    manifest = json.loads((run / store.MANIFEST).read_text())
    table = EdgeTable.open(run, manifest["models"], manifest["horizon_s"], manifest["base_period_s"])
    export_csv(table, run / CSV)
    shutil.rmtree(run / DIRECTORY)
    sums = {k: v for k, v in manifest["checksums"].items() if not k.startswith(DIRECTORY + "/")}
    manifest["checksums"] = {CSV: store.file_sha256(run / CSV), **sums}
    (run / store.MANIFEST).write_text(json.dumps(manifest, indent=2))


def damaged(file: str, damage: Callable[[str], str], *args: str, cmd: str = "compare",
            remove: bool = False) -> Callable:
    """``cmd`` (compare) on a copy of a completed run whose ``file`` was damaged (or removed)."""

    def setup(folder: Path) -> list[str]:
        path = folder / RUN / file
        if file == CSV:
            as_older_run(folder / RUN)
        if remove:
            path.unlink()
        else:
            path.write_text(damage(path.read_text()))
        return [cmd, RUN, *args]

    return setup


def plans(data: dict, state: Callable[[str], str]) -> None:
    signals = data["layout"]["signals"]
    for plan in ("plain", "merge"):
        for phase in signals[plan]:
            phase["state"] = state(phase["state"])


def short_green(data: dict) -> None:
    plain = data["layout"]["signals"]["plain"]
    plain[0]["duration"], plain[2]["duration"] = 1, 56


def rename_route(data: dict) -> None:
    data["demand"]["routes"]["m a<in"] = data["demand"]["routes"].pop("main")


def sumocfg_with(routes_xml: str, begin: float = 0, end: float = 600) -> Callable:
    def setup(folder: Path) -> list[str]:
        from tests.lift_nets import chain_net

        (folder / "my.rou.xml").write_text(routes_xml)
        shutil.copy(chain_net(folder / "net", [("A", 200.0, 1), ("B", 200.0, 1)]), folder / "my.net.xml")
        (folder / "my.sumocfg").write_text(
            '<configuration><input><net-file value="my.net.xml"/><route-files value="my.rou.xml"/>'
            f'</input><time><begin value="{begin:g}"/><end value="{end:g}"/></time></configuration>')
        return ["run", "my.sumocfg", "--out", "out", "--no-progress"]

    return setup


def _drop_last_lines(n: int) -> Callable[[str], str]:
    return lambda t: "\n".join(t.splitlines()[:-n]) + "\n"


def _duplicate_rows(t: str) -> str:
    lines = t.splitlines()
    return "\n".join(lines + lines[1:40]) + "\n"


def _cell(row: int, column: int, value: str) -> Callable[[str], str]:
    def change(t: str) -> str:
        lines = t.splitlines()
        cells = lines[row].split(",")
        cells[column] = value
        lines[row] = ",".join(cells)
        return "\n".join(lines) + "\n"

    return change


def _manifest(change: Callable[[dict], None]) -> Callable[[str], str]:
    def edit(t: str) -> str:
        data = json.loads(t)
        change(data)
        return json.dumps(data)

    return edit


_ALL_RED = lambda s: "r" * len(s)  # noqa: E731

CASES = [
    # scenario files: signals, unbounded work, ids and names
    Case("all-red signal plan", scenario(CORRIDOR, lambda d: plans(d, _ALL_RED)), 2, "is never green"),
    Case("green shorter than the reaction (lift fits the reaction to it)", scenario(CORRIDOR, short_green), 0, ""),
    Case("demand rate .inf", scenario(CORRIDOR, mutate("demand.routes.main.rates.0", float("inf"))), 2, "finite"),
    Case("demand rate nan", scenario(CORRIDOR, mutate("demand.routes.main.rates.0", float("nan"))), 2, "finite"),
    Case("demand interval .inf", scenario(CORRIDOR, mutate("demand.interval", float("inf"))), 2, "finite"),
    Case("demand 1e7 veh/h", scenario(CORRIDOR, mutate("demand.routes.main.rates.0", 1e7)), 2, "<= 36000"),
    Case("demand 30000 veh/h for 7 days", scenario(
        CORRIDOR, lambda d: d["demand"].update(interval=86400, routes={"main": {
            "edges": d["demand"]["routes"]["main"]["edges"], "rates": [30000] * 7}}), "--horizon", "604800"),
        2, "departures before the horizon"),
    Case("500 lanes", scenario(LANEDROP, mutate("layout.edges.0.lanes", 500)), 2, "<= 16"),
    Case("horizon 1e12 in the file", scenario(CORRIDOR, mutate("horizon", 1e12)), 2, "horizon"),
    Case("negative horizon in the file", scenario(CORRIDOR, mutate("horizon", -5)), 2, "horizon"),
    Case("seed 2^31 in the file", scenario(CORRIDOR, mutate("seed", 2**31)), 2, "<= 2147483647"),
    Case("vehicle 1e9 m long", scenario(CORRIDOR, mutate("vehicle.length", 1e9)), 2, "vehicle.length"),
    Case("link shorter than a vehicle (runs: it holds one per lane)",
         scenario(CORRIDOR, mutate("layout.link_length", 4.0)), 0, ""),
    Case("phases do not fill the cycle", scenario(CORRIDOR, mutate("layout.signals.cycle", 61)), 2, "cycle"),
    Case("name ../../escaped", scenario(CORRIDOR, lambda d: None, name="../../escaped"), 2, "name"),
    Case("name with a slash", scenario(CORRIDOR, lambda d: None, name="a/b"), 2, "name"),
    Case("empty name", scenario(CORRIDOR, lambda d: None, name=""), 2, "name"),
    Case("edge id with XML", scenario(LANEDROP, mutate("layout.edges.0.id", 'E1" type="x')), 2,
         "not a valid SUMO id"),
    Case("route name with space and <", scenario(CORRIDOR, rename_route), 2, "not a valid SUMO id"),
    Case("route edge with a comma", scenario(CORRIDOR, mutate("demand.routes.main.edges.0", "L0,L1")), 2,
         "not a valid SUMO id"),
    Case("observed edge with &", scenario(CORRIDOR, mutate("observed_edges", ["L1&L2"])), 2, "not a valid SUMO id"),
    Case("speed 1e-9 m/s", scenario(CORRIDOR, mutate("layout.speed", 1e-9)), 2, "layout.speed"),
    Case("signal offset 1e300 s", scenario(CORRIDOR, mutate("layout.signals.offset_step", 1e300)), 2, "offset_step"),
    Case("grid profile weight 1e308", scenario(GRID, mutate("demand.profile.0", 1e308)), 2, "profile[0]"),
    Case("grid turn share 1e308", scenario(GRID, lambda d: d["demand"].update(turns={"left": 1e308})), 2,
         "turns.left"),
    Case("unknown key", scenario(CORRIDOR, mutate("layout.lanes", 2)), 2, "unknown key"),
    Case("unknown kind", scenario(CORRIDOR, mutate("kind", "nosuch")), 2, "kind"),
    Case("string for a number", scenario(CORRIDOR, mutate("layout.link_length", "long")), 2, "must be a number"),
    # scenario files that are not YAML scenarios
    Case("duplicate YAML key", text(b"name: a\nname: b\nkind: corridor\n"), 2, "duplicate key"),
    Case("binary file", text(bytes(range(256)) * 4), 2, "UTF-8"),
    Case("latin-1 file", text("name: caf\xe9\n".encode("latin-1")), 2, "UTF-8"),
    Case("NUL bytes", text(b"name: a\x00\n"), 2, "NUL"),
    Case("recursive YAML alias", text(b"name: &a [*a]\n"), 2, "name"),
    Case("empty file", text(b""), 2, "mapping"),
    Case("a list, not a mapping", text(b"[1, 2]\n"), 2, "mapping"),
    Case("no such scenario file", cli("run", "nosuch.yaml", "--out", "out"), 2, "no such scenario file"),
    Case("no such built-in", cli("run", "nosuch", "--out", "out"), 2, "unknown scenario"),
    # presets
    Case("preset without lift", preset(lambda c: c.pop("lift")), 2, "corridor.lift: is required"),
    Case("preset without meso", preset(lambda c: c.pop("meso")), 2, "corridor.meso: is required"),
    Case("tau_f .inf", preset(lambda c: c["lift"].update(tau_f=float("inf"))), 2, "finite"),
    Case("reaction 100 s", preset(lambda c: c["lift"].update(reaction=100)), 2, "<= 60"),
    Case("reaction longer than the green (lift fits it, and says so)",
         preset(lambda c: c["lift"].update(reaction=30)), 0, ""),
    Case("micro step 1e-9 s", preset(lambda c: c["micro"].update(step=1e-9, action_step=1e-9)), 2, "[0.01, 10]"),
    Case("meso edgelength 1e-6 m", preset(lambda c: c["meso"].update(edgelength=1e-6)), 2, "edgelength"),
    Case("lwr max_step 1e-9 s", preset(lambda c: c.update(lwr={"max_step": 1e-9})), 2, "max_step"),
    Case("no such preset", cli("run", "corridor", "--params", "nosuch", "--out", "out"), 2, "unknown parameter preset"),
    # options
    Case("--horizon 600000000", cli("run", "corridor", "--horizon", "600000000", "--out", "out"), 2, "--horizon"),
    Case("--horizon nan", cli("run", "corridor", "--horizon", "nan", "--out", "out"), 2, "--horizon"),
    Case("--horizon inf", cli("run", "corridor", "--horizon", "inf", "--out", "out"), 2, "--horizon"),
    Case("--horizon 90", cli("run", "corridor", "--horizon", "90", "--out", "out"), 2, "multiple of 60"),
    Case("--horizon abc", cli("run", "corridor", "--horizon", "abc", "--out", "out"), 2, "--horizon"),
    Case("--seed 2147483648", cli("run", "corridor", "--horizon", "600", "--seed", "2147483648", "--out", "out"), 2,
         "--seed"),
    Case("--seed -1", cli("run", "corridor", "--seed", "-1", "--out", "out"), 2, "--seed"),
    Case("--out with a comma", cli("run", "corridor", "--horizon", "600", "--out", "res,v2"), 2, "comma"),
    Case("--models nosuch", cli("run", "corridor", "--models", "nosuch", "--out", "out"), 2, "unknown model"),
    Case("--models ,", cli("run", "corridor", "--models", ",", "--out", "out"), 2, "empty"),
    Case("--models lift,lift", cli("run", "corridor", "--models", "lift,lift", "--out", "out"), 2, "twice"),
    Case("--sigma nan", cli("run", "corridor", "--sigma", "nan", "--out", "out"), 2, "--sigma"),
    Case("no scenario argument", cli("run"), 2, "Missing argument"),
    Case("no such command", cli("nosuch"), 2, "No such command"),
    Case("calibrate --cycles 0", cli("calibrate", "corridor", "--cycles", "0", "--out", "p.yaml"), 2, "--cycles"),
    Case("calibrate --seeds 0", cli("calibrate", "corridor", "--seeds", "0", "--out", "p.yaml"), 2, "--seeds"),
    Case("calibrate --seeds 1000", cli("calibrate", "corridor", "--seeds", "1000", "--out", "p.yaml"), 2, "--seeds"),
    Case("calibrate grid --cycles 3", cli("calibrate", "grid", "--cycles", "3", "--out", "p.yaml"), 2, "--cycles"),
    Case("calibrate corridor --gap-seconds", cli("calibrate", "corridor", "--gap-seconds", "600", "--out", "p.yaml"), 2,
         "--gap-seconds"),
    Case("calibrate grid --gap-seconds 5", cli("calibrate", "grid", "--gap-seconds", "5", "--out", "p.yaml"), 2,
         "--gap-seconds 5"),
    Case("bench --repeat 1000000", cli("bench", "corridor", "--repeat", "1000000"), 2, "--repeat"),
    Case("build --out with a comma", cli("build", "corridor", "--out", "a,b"), 2, "comma"),
    # a user's SUMO files
    Case("sumocfg that is not XML", lambda f: (f / "x.sumocfg").write_text("<<<") and ["run", "x.sumocfg"], 2,
         "not a readable SUMO configuration"),
    Case("flow of 1e9 veh/h", sumocfg_with(
        '<routes><flow id="f" begin="0" end="600" vehsPerHour="1e9"><route edges="A B"/></flow></routes>'),
        2, "more than 2000000 departures"),
    Case("persons", sumocfg_with('<routes><person id="p" depart="0"><walk edges="A B"/></person></routes>'), 2,
         "persons"),
    Case("a departLane the edge does not have", sumocfg_with(
        '<routes><vehicle id="a" depart="1" departLane="5"><route edges="A B"/></vehicle></routes>'),
        2, "vehicle 'a': departLane=5: its first edge A has 1 lane(s)"),
    Case("sumocfg whose begin is after its end", sumocfg_with(
        '<routes><vehicle id="a" depart="1"><route edges="A B"/></vehicle></routes>', begin=600, end=300),
        2, "my.sumocfg: begin: 600 s is not before end (300 s)"),
    Case("a route with edges that do not connect", scenario(CORRIDOR, mutate("demand.routes.main.edges",
                                                                             ["L0", "L1", "L3"])),
         2, "s.yaml: demand.routes.main.edges: the network has no connection from L1 to L3"),
    # damaged results
    Case("--agg nan", damaged("manifest.json", lambda t: t, "--agg", "nan"), 2, "--agg", needs_run=True),
    Case("--agg inf", damaged("manifest.json", lambda t: t, "--agg", "inf"), 2, "--agg", needs_run=True),
    Case("--agg 5e-08", damaged("manifest.json", lambda t: t, "--agg", "5e-08"), 2, "--agg", needs_run=True),
    Case("--threshold nan", damaged("manifest.json", lambda t: t, "--threshold", "nan"), 2, "--threshold",
         needs_run=True),
    Case("truncated edges.csv", damaged(CSV, _drop_last_lines(50)), 2, "incomplete", needs_run=True),
    Case("edges.csv cut mid-line", damaged(CSV, lambda t: t[: len(t) // 2]), 2, "edges.csv", needs_run=True),
    Case("duplicated rows", damaged(CSV, _duplicate_rows), 2, "appears twice", needs_run=True),
    Case("negative density", damaged(CSV, _cell(5, 6, "-3")), 2, "not a number >= 0", needs_run=True),
    Case("NaN cell", damaged(CSV, _cell(5, 9, "nan")), 2, "not a number >= 0", needs_run=True),
    Case("text cell", damaged(CSV, _cell(5, 7, "lots")), 2, "not a number >= 0", needs_run=True),
    Case("edited density", damaged(CSV, _cell(5, 6, "99")), 2, "does not match", needs_run=True),
    Case("edited count", damaged(CSV, _cell(5, 11, "7")), 2, "changed or damaged", needs_run=True),
    Case("edited travel time", damaged("lift/tripinfo.xml", lambda t: t.replace('duration="', 'duration="1', 1)), 2,
         "changed or damaged", needs_run=True),
    Case("renamed column", damaged(CSV, lambda t: t.replace("density", "dens", 1)), 2, "missing",
         needs_run=True),
    Case("empty edges.csv", damaged(CSV, lambda t: ""), 2, "edges.csv", needs_run=True),
    Case("truncated edge table partition", damaged_bytes(LIFT_PART, lambda b: b[: len(b) // 2]), 2,
         "not a readable Parquet file", needs_run=True),
    Case("edited edge table partition", damaged_bytes(LIFT_PART, lambda b: b[:100] + bytes([b[100] ^ 1]) + b[101:]),
         2, "model=lift/part-0.parquet", needs_run=True),
    Case("removed edge table partition", damaged_bytes(LIFT_PART, None), 2, "not a readable Parquet file",
         needs_run=True),
    Case("invalid manifest", damaged("manifest.json", lambda t: t[:40]), 2, "not a valid manifest", needs_run=True),
    Case("Infinity in manifest", damaged("manifest.json", lambda t: t.replace('"horizon_s": 900.0', '"horizon_s": Infinity')),
         2, "not a valid manifest", needs_run=True),
    Case("manifest without models", damaged("manifest.json", _manifest(lambda d: d.pop("models"))), 2,
         "models: missing", needs_run=True),
    Case("manifest horizon as text", damaged("manifest.json", _manifest(lambda d: d.update(horizon_s="900"))), 2,
         "horizon_s", needs_run=True),
    Case("truncated tripinfo", damaged("lift/tripinfo.xml", lambda t: t[: len(t) // 2]), 2,
         "not a readable tripinfo file", needs_run=True),
    Case("tripinfo missing vehicles", damaged("micro/tripinfo.xml", lambda t: "\n".join(
        line for i, line in enumerate(t.splitlines()) if "<tripinfo " not in line or i % 3)), 2,
         "not the", needs_run=True),
    Case("manifest model '../../x'", damaged("manifest.json", _manifest(lambda d: d["models"].append("../../x"))), 2,
         "model '../../x' is unknown", needs_run=True),
    Case("manifest scenario '../../x'", damaged("manifest.json", _manifest(lambda d: d.update(scenario="../../x"))),
         2, "is not a valid name", needs_run=True),
    Case("not a run folder", cli("compare", "."), 2, "not a completed run folder"),
    Case("compare on a missing run folder", cli("compare", "out/nope"), 2, "out/nope: no such run folder"),
    Case("timespace on a missing run folder", cli("timespace", "out/nope"), 2, "out/nope: no such run folder"),
    Case("ncurves on a missing run folder", cli("ncurves", "out/nope"), 2, "out/nope: no such run folder"),
    Case("report on a missing run folder", cli("report", "out/nope"), 2, "out/nope: no such run folder"),
    Case("--agg 7200.0000001", damaged("manifest.json", lambda t: t, "--agg", "7200.0000001"), 2,
         "--agg 7200.0000001: must be", needs_run=True),
    Case("ncurves on a run without stays", damaged("lift/stays.parquet", lambda t: t, cmd="ncurves", remove=True), 2,
         "stays.parquet: missing: the run folder is damaged", needs_run=True),
    Case("clean a folder that does not exist", cli("clean", "--out", "nope"), 2, "--out nope: no such folder"),
    Case("--seeds 2147483648", cli("sweep", "corridor", "--seeds", "2147483648", "--out", "out"), 2,
         "--seeds 2147483648: seed 2147483648 must be in [0, 2147483647]"),
    Case("--seeds 5-2147483648", cli("sweep", "corridor", "--seeds", "2147483640-2147483648", "--out", "out"), 2,
         "seed 2147483648 must be in [0, 2147483647]"),
    Case("--scheduler that is no address", cli("sweep", "corridor", "--seeds", "1", "--scheduler", "nope://x",
                                              "--out", "out"), 2, "--scheduler nope://x: not a scheduler address"),
    Case("--scheduler without a port", cli("sweep", "corridor", "--seeds", "1", "--scheduler", "tcp://host",
                                          "--out", "out"), 2, "--scheduler tcp://host: not a scheduler address"),
    # a sound run, for contrast
    Case("a sound run", cli("run", "corridor", "--horizon", "120", "--models", "lift", "--out", "out",
                            "--no-progress"), 0, ""),
]


def prepare(case: Case, folder: Path, run: Path | None = None) -> list[str]:
    """Write the case's files into ``folder`` (a copy of ``run`` too, if it needs one)."""
    folder.mkdir(parents=True, exist_ok=True)
    if case.needs_run:
        shutil.copytree(run, folder / RUN, symlinks=True)
    return case.setup(folder)


def outside_out(folder: Path, before: set[Path]) -> list[Path]:
    """Files the case wrote into its folder other than under ``out/``."""
    return sorted(p for p in folder.rglob("*") if p not in before and p.is_file()
                  and "out" not in p.relative_to(folder).parts[:1] and RUN not in p.relative_to(folder).parts[:1])


def looks_complete(folder: Path) -> list[Path]:
    """Run folders under ``out/`` that a failed case must not leave: any not hidden, but for
    one whose manifest names the models that failed (the others' results are published)."""
    return sorted(p.parent for p in (folder / "out").glob("*/*/manifest.json")
                  if not p.parent.name.startswith(".") and not json.loads(p.read_text()).get("failed_models"))


def main() -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        proc = subprocess.run([sys.executable, "-m", "lift_bench", "run", "corridor", "--horizon", "900",
                               "--out", str(tmp / "base"), "--no-progress"], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        run = (tmp / "base" / "corridor" / "latest").resolve()
        print("| case | exit | want | s | first line of stderr |\n|---|---|---|---|---|")
        for i, case in enumerate(CASES):
            folder = tmp / f"case{i}"
            args = prepare(case, folder, run)
            start = time.perf_counter()
            try:
                proc = subprocess.run([sys.executable, "-m", "lift_bench", *args], cwd=folder, capture_output=True,
                                      text=True, timeout=60)
                code, first = proc.returncode, (proc.stderr.strip().splitlines() or [""])[0]
            except subprocess.TimeoutExpired:
                code, first = "hang", ""
            flag = "" if code == case.exit and case.says in first else " **MISMATCH**"
            print(f"| {case.name} | {code} | {case.exit} | {time.perf_counter() - start:.1f} | "
                  f"`{first[:160]}`{flag} |")


if __name__ == "__main__":
    main()
