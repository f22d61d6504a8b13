"""Run one SUMO simulation through libsumo and write the outputs every model writes.

Outputs in the model's folder: ``edgedata.xml`` (SUMO ``edgeData`` at the base period, all
edges in every interval), ``tripinfo.xml`` (unfinished trips included) and ``sumo.log``.
libsumo holds one simulation per process: call this only in a worker process.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from ..scenarios import BuiltScenario
from ..sumo_tools import binary
from . import BASE_PERIOD, EDGEDATA, TRIPINFO

Progress = Callable[[float], None]


def edgedata_additional(folder: Path) -> Path:
    path = folder / "edgedata.add.xml"
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<additional>\n'
        f'    <edgeData id="base" period="{BASE_PERIOD:g}" file="{EDGEDATA}" excludeEmpty="false"/>\n'
        "</additional>\n"
    )
    return path


def run_sumo(
    built: BuiltScenario,
    out: Path,
    horizon: float,
    step: float,
    options: list[str],
    progress: Progress,
    setup: Callable[[object], None] | None = None,
) -> None:
    """Simulate ``built`` until ``horizon`` with extra SUMO ``options``.

    ``setup(libsumo)`` runs after loading and before the first step (e.g. to set vType
    parameters that have no command-line option). Teleporting is off: a benchmark of
    congestion must not let jammed vehicles jump ahead.
    """
    import libsumo

    out.mkdir(parents=True, exist_ok=True)
    additional = edgedata_additional(out)
    args = [
        binary("sumo"),
        "--net-file", str(built.net),
        "--route-files", str(built.routes),
        "--additional-files", str(additional),
        "--begin", "0",
        "--end", f"{horizon:g}",
        "--step-length", f"{step:g}",
        "--seed", str(built.seed),
        "--time-to-teleport", "-1",
        "--precision", "4",
        "--tripinfo-output", str(out / TRIPINFO),
        "--tripinfo-output.write-unfinished", "true",
        "--log", str(out / "sumo.log"),
        "--no-step-log", "true",
        "--duration-log.statistics", "true",
        *options,
    ]
    libsumo.start(args)
    try:
        if setup is not None:
            setup(libsumo)
        t = 0.0
        while t < horizon:
            t = min(t + BASE_PERIOD, horizon)
            libsumo.simulationStep(t)
            progress(t)
    finally:
        libsumo.close()
