"""SUMO's classic mesoscopic model (Eissfeldt's segment headways), and meso-LTM beside it.

The paper sets ``edgelength`` longer than any edge so edges are not split into segments.
meso-LTM (SUMO >= 1.28, ``--meso-ltm``) runs with the same options plus that switch.
SUMO 1.28 crashes with ``--meso-lane-queue`` on networks where a lane fans out into
several lanes (``sumo_tools.lane_queue_hazards``); with ``lane_queue_guard`` both run
without lane queues there, and the run's notes say so.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ..presets import MesoParams, ModelParams
from ..scenarios import BuiltScenario
from ..sumo_tools import lane_queue_hazards
from . import point_note
from .sumo_run import Progress, run_sumo


def meso_options(p: MesoParams) -> list[str]:
    def flag(value: bool) -> str:
        return "true" if value else "false"

    return [
        "--mesosim", "true",
        "--meso-edgelength", f"{p.edgelength:g}",
        "--meso-tauff", f"{p.tauff:g}",
        "--meso-taufj", f"{p.taufj:g}",
        "--meso-taujf", f"{p.taujf:g}",
        "--meso-taujj", f"{p.taujj:g}",
        "--meso-jam-threshold", f"{p.jam_threshold:g}",
        "--meso-junction-control", flag(p.junction_control),
        "--meso-tls-penalty", f"{p.tls_penalty:g}",
        "--meso-multi-queue", flag(p.multi_queue),
        "--meso-lane-queue", flag(p.lane_queue),
    ]


def guarded(p: MesoParams, net: Path) -> tuple[MesoParams, list[str]]:
    """The parameters meso runs with on ``net``, and the internal lanes that made it switch
    lane queues off (none: as given)."""
    if not (p.lane_queue and p.lane_queue_guard):
        return p, []
    import sumolib

    hazards = lane_queue_hazards(sumolib.net.readNet(str(net), withInternal=True))
    return (dataclasses.replace(p, lane_queue=False), hazards) if hazards else (p, [])


def describe(built: BuiltScenario, params: ModelParams) -> tuple[list[str], dict]:
    """Meso's segments hold points: a lone car over a 300 m edge at 14.72 m/s has 20.38
    sampled seconds in meso, 20.72 in micro (SUMO 1.28)."""
    points = point_note("meso and meso-ltm", "count")
    _, hazards = guarded(params.meso, built.net)
    if not hazards:
        return [points], {}
    shown = ", ".join(hazards[:3]) + (", ..." if len(hazards) > 3 else "")
    note = (f"meso and meso-ltm run without lane queues (--meso-lane-queue false, the preset says true): SUMO "
            f"1.28 crashes with them on this network, which has {len(hazards)} internal lane(s) wider than the "
            f"edge they are entered from ({shown}; docs/known-sumo-issues.md)")
    return [note, points], {"lane_queue_off_for": hazards}


def run(built: BuiltScenario, params: ModelParams, horizon: float, out: Path, progress: Progress,
        xml: bool = False) -> None:
    p, _ = guarded(params.meso, built.net)
    run_sumo(built, out, horizon, p.step, meso_options(p), progress, xml=xml)


def run_ltm(built: BuiltScenario, params: ModelParams, horizon: float, out: Path, progress: Progress,
            xml: bool = False) -> None:
    p, _ = guarded(params.meso, built.net)
    run_sumo(built, out, horizon, p.step, [*meso_options(p), "--meso-ltm", "true"], progress, xml=xml)
