"""``liftbench bench``: wall time and peak memory of each model on one scenario, or on a
sweep of grid sizes.

Models run one after another, each in a fresh worker process, so a timing is never shared
with another simulation on the same core; with ``repeat`` > 1 they take turns, round by
round, and the fastest of each counts. Peak memory is that model's own process (interpreter
and imports included). Speeds are compared as ratios from the same run.

A size sweep (``sizes``) runs a grid scenario at several sizes with the demand scaled to
keep the load: the vehicle-link events per road edge of the scenario at its own size. The
random walks lengthen less than the side (on the 5, 10 and 15 grids at a count in
proportion to the side, 268, 229 and 200 events per edge), so the count is set from a
first build at that proportion, and the sized scenario built again. Cost is set against
vehicle-link events (the links of every departure's route), the work any model must do.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import staging
from .config import GRID_SIZE, MAX_DEPARTURES, GridDemand, GridLayout
from .errors import UserError
from .runner import RunRequest, check_models, run_one
from .scenarios import build
from .workers import in_fresh_process

BENCH_COLUMNS = ["model", "scenario", "size", "vehicles", "vehicle_link_events", "wall_s", "peak_mib"]


@dataclass(frozen=True)
class Bench:
    """One scenario's timings: per model, best wall time (s) and peak RSS (MiB)."""

    scenario: str
    size: int | None  # grid side, for a grid
    vehicles: int
    events: int  # vehicle-link events: the route links of every departure
    stats: dict[str, dict]

    def rows(self) -> list[dict]:
        return [{"model": m, "scenario": self.scenario, "size": self.size, "vehicles": self.vehicles,
                 "vehicle_link_events": self.events, "wall_s": s["wall_time_s"], "peak_mib": s["peak_rss_mib"]}
                for m, s in self.stats.items()]


def benchmark(request: RunRequest, repeat: int = 1) -> Bench:
    return benchmark_all([request], repeat)[0]


def benchmark_all(requests: list[RunRequest], repeat: int = 1) -> list[Bench]:
    """A Bench per request. Everything is built and checked first; then round by round,
    every model of every request once a round, so that a slow spell of the machine (this
    one's timings vary by 20 % from minute to minute) hits every model and every size
    alike, and the fastest round of each counts."""
    with tempfile.TemporaryDirectory(prefix="liftbench-bench-") as tmp:
        builts = []
        for j, request in enumerate(requests):
            builts.append(build(request.scenario, Path(tmp) / f"scenario-{j}"))
            check_models(builts[-1], request)
        runs: dict[tuple[int, str], list[dict]] = {(j, m): [] for j, r in enumerate(requests) for m in r.models}
        for k in range(repeat):
            for j, (request, built) in enumerate(zip(requests, builts)):
                for model in request.models:
                    args = (model, built, request.params, request.horizon, Path(tmp) / f"{j}-{model}-{k}")
                    runs[(j, model)].append(in_fresh_process(run_one, *args))
        benches = []
        for j, (request, built) in enumerate(zip(requests, builts)):
            sc, routes = request.scenario, route_lengths(built)
            stats = {m: {"wall_time_s": min(r["wall_time_s"] for r in runs[(j, m)]),
                         "peak_rss_mib": max(r["peak_rss_mib"] for r in runs[(j, m)])} for m in request.models}
            size = sc.layout.size if isinstance(sc.layout, GridLayout) else None
            benches.append(Bench(sc.name, size, len(routes), sum(routes), stats))
    return benches


def resized(request: RunRequest, size: int | None, vehicles: int | None) -> RunRequest:
    """The request on its grid at ``size`` (None: its own), with ``vehicles`` (None: its
    demand's) at the grid's own size, scaled in proportion to the side (``at_load`` then
    sets the count that keeps the load)."""
    sc = request.scenario
    if not isinstance(sc.layout, GridLayout):
        raise UserError(f"--sizes/--vehicles: scenario {sc.name!r} is of kind {sc.kind}; only a grid has a size")
    base_size, size = sc.layout.size, size or sc.layout.size
    problem = GRID_SIZE(size)
    if problem:
        raise UserError(f"--sizes: {size} {problem}")
    demand: GridDemand = sc.demand
    count = round((demand.vehicles if vehicles is None else vehicles) * size / base_size)
    if not 1 <= count <= MAX_DEPARTURES:
        raise UserError(f"--vehicles: {count} vehicles at size {size} must be in [1, {MAX_DEPARTURES}]")
    scenario = dataclasses.replace(sc, layout=dataclasses.replace(sc.layout, size=size),
                                   demand=dataclasses.replace(demand, vehicles=count))
    return dataclasses.replace(request, scenario=scenario)


def route_lengths(built) -> list[int]:
    """The links of each departure's route."""
    with open(built.departures, newline="") as fh:
        return [len(row["edges"].split()) for row in csv.DictReader(fh)]


def load(request: RunRequest) -> float:
    """Vehicle-link events per road edge of the request's scenario, built."""
    import sumolib

    from .sumo_tools import road_edges

    with tempfile.TemporaryDirectory(prefix="liftbench-load-") as tmp:
        built = build(request.scenario, Path(tmp) / "scenario")
        return sum(route_lengths(built)) / len(road_edges(sumolib.net.readNet(str(built.net))))


def at_load(request: RunRequest, target: float) -> RunRequest:
    """The request with its vehicle count scaled so that its load is ``target``."""
    demand = request.scenario.demand
    count = round(demand.vehicles * target / load(request))
    if not 1 <= count <= MAX_DEPARTURES:
        raise UserError(f"--sizes: {count} vehicles at size {request.scenario.layout.size} (to keep the load) "
                        f"must be in [1, {MAX_DEPARTURES}]")
    scenario = dataclasses.replace(request.scenario, demand=dataclasses.replace(demand, vehicles=count))
    return dataclasses.replace(request, scenario=scenario)


def sweep(request: RunRequest, sides, vehicles: int | None, repeat: int) -> list[Bench]:
    """A Bench per grid side at the load of the scenario's own size (every side checked
    before the first runs), the sizes taking turns round by round (``benchmark_all``)."""
    sized = [resized(request, side, vehicles) for side in sides]
    target = load(resized(request, None, vehicles))
    return benchmark_all([at_load(first_guess, target) for first_guess in sized], repeat)


def cost_exponent(events, walls) -> float:
    """Slope of log(wall time) against log(events), least squares (nan with < 2 sizes)."""
    x, y = np.log(np.asarray(events, float)), np.log(np.asarray(walls, float))
    if len(x) < 2 or np.ptp(x) == 0:
        return math.nan
    return float(np.polyfit(x, y, 1)[0])


def write_benches(benches: list[Bench], folder: Path) -> Path:
    """``bench.csv`` and ``ratios.csv`` (lift / meso-ltm wall time per size, where both ran)
    into ``folder`` (replaced whole); with more than one size, also ``exponents.csv`` (cost
    exponent per model) and the log-log figure ``bench.png/.svg``. Returns the folder."""
    from . import plots

    rows = [r for b in benches for r in b.rows()]
    with staging.replacing(folder) as tmp:
        _write_csv(tmp / "bench.csv", BENCH_COLUMNS, rows)
        _write_csv(tmp / "ratios.csv", ["size", "vehicle_link_events", "lift_over_meso_ltm"], ratios(benches))
        if len(benches) > 1:
            slopes = exponents(benches)
            _write_csv(tmp / "exponents.csv", ["model", "cost_exponent"], slopes)
            plots.bench_scaling(rows, {r["model"]: r["cost_exponent"] for r in slopes},
                                f"{benches[0].scenario}: wall time against vehicle-link events", tmp / "bench")
    return folder


def ratios(benches: list[Bench]) -> list[dict]:
    return [{"size": b.size, "vehicle_link_events": b.events,
             "lift_over_meso_ltm": round(b.stats["lift"]["wall_time_s"] / b.stats["meso-ltm"]["wall_time_s"], 3)}
            for b in benches if "lift" in b.stats and "meso-ltm" in b.stats]


def exponents(benches: list[Bench]) -> list[dict]:
    """Per model, the cost exponent of its wall time in vehicle-link events over ``benches``."""
    rows = [r for b in benches for r in b.rows()]
    models = list(dict.fromkeys(r["model"] for r in rows))
    out = []
    for model in models:
        mine = [r for r in rows if r["model"] == model]
        slope = cost_exponent([r["vehicle_link_events"] for r in mine], [r["wall_s"] for r in mine])
        out.append({"model": model, "cost_exponent": round(slope, 3)})
    return out


def _write_csv(path: Path, columns: list[str], rows: list[dict]) -> None:
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


def format_table(bench: Bench, horizon: float) -> str:
    size = f", size {bench.size}" if bench.size else ""
    lines = [f"scenario {bench.scenario}{size}, horizon {horizon:g} s, {bench.vehicles} vehicles, "
             f"{bench.events} vehicle-link events", f"{'model':<10}{'wall s':>10}{'peak MiB':>10}"]
    for model, s in bench.stats.items():
        lines.append(f"{model:<10}{s['wall_time_s']:>10.3f}{s['peak_rss_mib']:>10.1f}")
    for r in ratios([bench]):
        lines.append(f"wall time lift / meso-ltm = {r['lift_over_meso_ltm']:.2f}")
    return "\n".join(lines)
