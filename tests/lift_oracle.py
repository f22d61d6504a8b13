"""The LIFT engine's recorded behaviour, the oracle any faster engine must reproduce exactly.

For each case (a scenario at a short horizon, with the engine's optional features switched
on in some) and step (dt = 0.25 and the exact dt = 0), one gzipped CSV in
``tests/data/lift_exits/`` lists every vehicle's stay on every link: entry and exit steps,
their exact due times (``repr``, so equal means bit-equal) and the exit's rank in the order
the engine processed exits. The files were written by the engine as it stood before its
speed-up (issue 11), with

    python tests/lift_oracle.py

which must never be rerun to make a changed engine pass.
"""

from __future__ import annotations

import dataclasses
import gzip
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run as a script
    sys.path.insert(0, str(ROOT))

from lift_bench.config import with_overrides  # noqa: E402
from lift_bench.scenarios import load_scenario  # noqa: E402
from lift_bench.models.lift_model import simulate  # noqa: E402
from lift_bench.presets import load_preset  # noqa: E402
from lift_bench.scenarios import build  # noqa: E402

DATA = Path(__file__).resolve().parent / "data" / "lift_exits"
# case -> (scenario, preset, horizon, LiftParams changes, signals at route ends)
CASES = {
    "corridor": ("corridor", "paper", 3600.0, {}, False),
    "corridor-calibrated": ("corridor", "calibrated", 3600.0, {}, False),  # stop offset, measured reaction
    "lanedrop": ("lanedrop", "paper", 1800.0, {}, False),
    "grid": ("grid", "paper", 2400.0, {"tau_turn": 2.5, "startup_headways": (3.03, 2.0)}, True),
}
STEPS = (0.25, 0.0)
HEADER = "vehicle,link,leg,entry,entry_due,exit,exit_due,exit_rank"


def oracle_file(case: str, dt: float) -> Path:
    return DATA / f"{case}-dt{dt:g}.csv.gz"


def exit_sequence(case: str, dt: float, folder: Path) -> str:
    """The CSV text of the engine's visits in ``case``."""
    scenario, preset, horizon, changes, route_end_signals = CASES[case]
    sc = with_overrides(load_scenario(scenario), horizon=horizon)
    built = dataclasses.replace(build(sc, folder / case), signals_at_route_ends=route_end_signals)
    params = load_preset(preset, sc.name, sc.kind).for_scenario(sc.name, sc.kind)
    # the rules added since (issue 23) off: the oracle holds where they do not apply
    lift = dataclasses.replace(params.lift, dt=dt, movement_speeds=False, yielding=False, turn_startup=False, speed_changes=False,
                               rear_on_edge=False, **changes)
    _, result, _, _ = simulate(built, lift, sc.horizon)
    visits = [(lid, v) for lid, vs in sorted(result.visits.items()) for v in vs]
    order = sorted((v.exit_seq, i) for i, (_, v) in enumerate(visits) if v.exit_seq is not None)
    rank = {i: r for r, (_, i) in enumerate(order)}
    lines = [HEADER]
    for i, (lid, v) in enumerate(visits):
        lines.append(",".join([result.departures[v.vehicle].id, lid, str(v.leg), repr(v.entry), repr(v.entry_due),
                               repr(v.exit), repr(v.exit_due), str(rank.get(i, ""))]))
    return "\n".join(lines) + "\n"


def main() -> None:
    DATA.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for case in CASES:
            for dt in STEPS:
                text = exit_sequence(case, dt, Path(tmp))
                with gzip.GzipFile(oracle_file(case, dt), "wb", mtime=0) as fh:
                    fh.write(text.encode())
                print(f"{oracle_file(case, dt).name}: {text.count(chr(10)) - 1} visits")


if __name__ == "__main__":
    main()
