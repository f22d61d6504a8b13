"""micro-twin: SUMO's micro again, every departure moved by a seeded uniform draw within
TWIN_JITTER seconds either way. Its distance to micro is micro's own spread: how far the
reference moves when nothing but the departures' last half second changes. A model is
judged against micro, so that distance is the least it can be expected to keep (on a
netgenerate signal grid micro-twin's congested-edge median is 0.46-0.59 of meso-ltm's,
``docs/findings.md``). Opt-in: a run holds it only when ``--models`` names it.
"""

from __future__ import annotations

import random
import xml.etree.ElementTree as ET
from pathlib import Path

from ..presets import ModelParams
from ..scenarios import BuiltScenario
from .micro import run_micro
from .sumo_run import Progress

TWIN_JITTER = 0.5  # s, either way
TWIN_ROUTES = "twin.rou.xml"
_DEPARTING = ("vehicle", "trip")
_SEED_SALT = 7919  # the draws differ from the scenario's own, which use its seed as is


def jittered_routes(routes: Path, seed: int, out: Path, jitter: float = TWIN_JITTER) -> Path:
    """``routes`` with each vehicle's and trip's numeric depart moved by a uniform draw in
    [-jitter, jitter] (seeded: the same file for the same seed), never before 0, written to
    ``out``. Each run of consecutive departures is sorted again by its new times (a
    definition between them stays where it is, before the vehicles that use it)."""
    tree = ET.parse(routes)
    root = tree.getroot()
    draw = random.Random(seed * _SEED_SALT + 1)
    children = list(root)
    run: list[int] = []
    for index, child in enumerate([*children, None]):
        if child is not None and child.tag in _DEPARTING and _is_number(child.get("depart")):
            child.set("depart", f"{max(0.0, float(child.get('depart')) + draw.uniform(-jitter, jitter)):.2f}")
            run.append(index)
            continue
        if len(run) > 1:
            ordered = sorted((children[i] for i in run), key=lambda e: float(e.get("depart")))
            for i, element in zip(run, ordered):
                root[i] = element
        run = []
    out.parent.mkdir(parents=True, exist_ok=True)
    tree.write(out, encoding="UTF-8", xml_declaration=True)
    return out


def _is_number(value: str | None) -> bool:
    try:
        float(value)
    except (TypeError, ValueError):
        return False
    return True


def run(built: BuiltScenario, params: ModelParams, horizon: float, out: Path, progress: Progress,
        xml: bool = False) -> None:
    routes = jittered_routes(built.routes, built.seed, out / TWIN_ROUTES)
    run_micro(built, out, horizon, params.micro, progress, xml=xml, routes=routes)


def describe(built: BuiltScenario, params: ModelParams) -> tuple[list[str], dict]:
    return [f"micro-twin is micro with every departure moved by a seeded uniform draw within {TWIN_JITTER:g} s "
            f"either way: its distance to micro is micro's own spread, the least a model can be expected to "
            f"keep"], {}
