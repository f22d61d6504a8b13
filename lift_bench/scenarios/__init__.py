"""Built-in scenarios: one module per layout kind, each turning a config into a SUMO network.

``build`` adds what all scenarios share: the seeded departures, the route file, the
departures table and the build record.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from ..config import Scenario
from . import corridor, lanedrop
from .common import BuiltScenario, write_build_info, write_demand

NETWORK_BUILDERS = {"corridor": corridor.build_network, "lanedrop": lanedrop.build_network}


def build(scenario: Scenario, folder: Path) -> BuiltScenario:
    """Build ``scenario`` into ``folder`` (replaced as a whole; never left half-written)."""
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    try:
        NETWORK_BUILDERS[scenario.kind](scenario, tmp)
        departures = write_demand(scenario, tmp)
        write_build_info(scenario, tmp, len(departures))
        if folder.exists():
            shutil.rmtree(folder)
        tmp.rename(folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return BuiltScenario(scenario.name, folder, scenario.horizon, scenario.seed, scenario.signals_at_route_ends)


__all__ = ["BuiltScenario", "build"]
