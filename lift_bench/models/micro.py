"""SUMO's microscopic simulation (Krauss) with the paper's settings.

Step 0.25 s, action step 1 s with the ballistic update set explicitly. Driver imperfection
``sigma`` and the Krauss ``tau`` come from the preset and are set on every vehicle type
through libsumo (a user's own types too: the preset, not the route file, parameterises the
model), so the scenario's route file stays model-neutral. Lane-change parameters, which
libsumo's vehicle types do not pass on to their vehicles, go on the types of a copy of the
route file in the run folder (``lane_change_routes``). ``run_micro`` puts these together;
the calibration experiments run through it too, as they must drive exactly the vehicles
the benchmark drives.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from ..presets import MicroParams, ModelParams
from ..scenarios import BuiltScenario
from . import FCD
from .sumo_run import Progress, run_sumo


def micro_options(p: MicroParams) -> list[str]:
    return [
        "--step-method.ballistic", "true",
        "--default.action-step-length", f"{p.action_step:g}",
        "--default.carfollowmodel", "Krauss",
    ]


def micro_setup(p: MicroParams):
    def setup(libsumo) -> None:
        for vtype in libsumo.vehicletype.getIDList():
            libsumo.vehicletype.setImperfection(vtype, p.sigma)
            libsumo.vehicletype.setTau(vtype, p.tau)
            libsumo.vehicletype.setActionStepLength(vtype, p.action_step, True)

    return setup


LANE_CHANGE_ROUTES = "lane-change.rou.xml"
DEFAULT_VEHTYPE = "DEFAULT_VEHTYPE"  # the type of a vehicle that names none


def lane_change_routes(routes: Path, p: MicroParams, folder: Path) -> Path:
    """The route file micro reads: ``routes`` itself, or, where the preset sets lane-change
    parameters, a copy in ``folder`` with them on every vehicle type (over the file's own),
    SUMO's default type included: an imported city's trips name no type at all."""
    if not p.lane_change:
        return routes
    tree = ET.parse(routes)
    root = tree.getroot()
    if not any(vtype.get("id") == DEFAULT_VEHTYPE for vtype in root.iter("vType")):
        root.insert(0, ET.Element("vType", id=DEFAULT_VEHTYPE))  # SUMO takes it for its default
    for vtype in root.iter("vType"):
        for name, value in sorted(p.lane_change.items()):
            vtype.set(name, f"{value:g}")
    folder.mkdir(parents=True, exist_ok=True)
    tree.write(folder / LANE_CHANGE_ROUTES, encoding="UTF-8", xml_declaration=True)
    return folder / LANE_CHANGE_ROUTES


def run_micro(built: BuiltScenario, out: Path, horizon: float, p: MicroParams, progress: Progress,
              options: tuple[str, ...] = (), routes: Path | None = None, **kwargs) -> None:
    """``run_sumo`` with micro's settings of ``p`` (and more SUMO ``options``), on the
    scenario's route file or ``routes``; ``kwargs`` are run_sumo's (observe, additional, xml)."""
    run_sumo(built, out, horizon, p.step, [*micro_options(p), *options], progress, micro_setup(p),
             routes=lane_change_routes(routes or built.routes, p, out), **kwargs)


def run(built: BuiltScenario, params: ModelParams, horizon: float, out: Path, progress: Progress,
        xml: bool = False, trajectories: bool = False) -> None:
    fcd = ("--fcd-output", str(out / FCD), "--fcd-output.attributes", "lane,pos", "--device.fcd.period", "1")
    run_micro(built, out, horizon, params.micro, progress, fcd if trajectories else (), xml=xml)


def run_with_trajectories(built: BuiltScenario, params: ModelParams, horizon: float, out: Path,
                          progress: Progress, xml: bool = False) -> None:
    """``run``, also writing FCD: each vehicle's lane and position every second (large: a
    run writes it only when asked, for ``timespace --trajectories``)."""
    run(built, params, horizon, out, progress, xml, trajectories=True)
