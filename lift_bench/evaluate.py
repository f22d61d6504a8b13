"""``compare``: read a run folder, compute the numbers, draw the figures, write them; and
the run (``Run``) and sweep (``SweepRuns``) folders that ``compare``, ``fd`` (``diagrams``)
and the sweep's comparison (``sweep_compare``) read.

Outputs go into the run folder, named by their options (``output_name``):
``compare-<agg>s-t<threshold>/`` (density.png/.svg, metrics.csv/.md, travel_times.csv).
"""

from __future__ import annotations

import hashlib
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from . import analysis, plots, staging, standstills, store, sweep_plan
from .edge_table import EdgeTable
from .config import REFERENCE_MODELS, SCENARIO_NAME
from .errors import UserError
from .models import KNOWN_MODELS, TRIPINFO


TOP_EDGES = 12


@dataclass(frozen=True)
class EdgeSelection:
    edges: list[str]
    reason: str  # how they were chosen, said beside every figure and table that shows them


@dataclass(frozen=True)
class Run:
    folder: Path
    manifest: dict
    edge_store: EdgeTable  # read lazily: the models, edges and columns asked for

    @classmethod
    def load(cls, folder: Path) -> "Run":
        manifest = store.read_manifest(folder)
        unknown = [m for m in manifest["models"] if m not in KNOWN_MODELS]
        if unknown or not SCENARIO_NAME.fullmatch(manifest["scenario"]):
            what = f"model {unknown[0]!r} is unknown" if unknown else f"scenario {manifest['scenario']!r} is not a valid name"
            raise UserError(f"{folder / store.MANIFEST}: {what}")
        table = EdgeTable.open(folder, manifest["models"], manifest["horizon_s"], manifest["base_period_s"])
        for name in table.files:
            store.verify(folder, manifest, name)
        return cls(folder, manifest, table)

    @property
    def table(self) -> pd.DataFrame:
        """The whole edge table (a small run's; analysis reads ``edge_store`` lazily)."""
        return self.edge_store.read(self.manifest["models"])

    @property
    def reference(self) -> str:
        """The scenario's reference model (runs made before scenarios named one: micro)."""
        return self.manifest.get("reference", "micro")

    def references(self, primary: str) -> list[str]:
        """``primary`` and every other reference model the run holds (micro, lwr)."""
        others = [m for m in REFERENCE_MODELS if m != primary and m in self.manifest["models"]]
        return [primary, *others]

    @property
    def scenario_dir(self) -> Path:
        return self.folder / "scenario"

    @property
    def net(self) -> Path:
        return self.scenario_dir / f"{self.manifest['scenario']}.net.xml"

    @property
    def run_id(self) -> str:
        """The run's id (its folder's name; a ``latest`` link names no run)."""
        run_id = self.manifest.get("run_id")
        return run_id if isinstance(run_id, str) and run_id else Path(self.folder).resolve().name

    @property
    def failed(self) -> dict[str, str]:
        """Models that failed in this run -> their error (their logs: ``<model>.failed/``)."""
        return {m: v["error"] for m, v in self.manifest.get("failed_models", {}).items()}

    def failed_lines(self) -> list[str]:
        """One line per failed model, for every output that lists the models."""
        return [f"{m} failed in this run, no results: {error}" for m, error in self.failed.items()]

    @property
    def gridlock(self) -> dict:
        """Per model that deadlocked: vehicles, since_s, junctions, edges (``standstills``)."""
        return self.manifest.get("gridlock") or {}

    def until_gridlock(self, agg: float) -> float | None:
        """The end of the last ``agg`` period before the first deadlock (None: none)."""
        onset = standstills.first_deadlock(self.gridlock)
        if onset is None:
            return None
        window = math.floor(onset / agg + 1e-9) * agg
        if window <= 0:
            raise UserError(f"--until-gridlock: the first deadlock began at {onset:g} s, before the first "
                            f"{agg:g}-s period ended: nothing is left to compare")
        return window

    def gridlock_lines(self, window: float | None) -> list[str]:
        """A line per deadlocked model, and where the metrics end because of it."""
        lines = [f"{m}: {r['vehicles']} vehicle(s) deadlocked (standing for more than {standstills.DEADLOCK:g} s "
                 f"at the horizon), the first since {r['since_s']:g} s" for m, r in self.gridlock.items()]
        if window is not None:
            lines.append(f"--until-gridlock: metrics over 0-{window:g} s, before the first deadlock")
        return lines

    def models(self, chosen) -> list[str]:
        have = self.manifest["models"]
        if not chosen:
            return list(have)
        missing = [m for m in chosen if m not in have]
        if missing and missing[0] in self.failed:
            raise UserError(f"--models: {missing[0]} failed in run {self.run_id}, it has no results: "
                            f"{self.failed[missing[0]]}")
        if missing:
            raise UserError(f"--models: {missing[0]!r} is not in run {self.run_id} (has: {', '.join(have)})")
        return list(chosen)

    @property
    def all_edges(self) -> list[str]:
        return self.edge_store.edges

    def edges(self, chosen, ref: str, top: int = TOP_EDGES) -> "EdgeSelection":
        """The edges to show: ``chosen``, else the scenario's observed edges, else all of
        them when there are at most ``top``, else the ``top`` with the largest mean
        density per lane of ``ref`` (of every model, if the run has no ``ref``) among those
        at least one vehicle long, where there are ``top`` of them: SUMO counts a vehicle
        on every edge it overlaps, so a city's 0.2 m stub shows thousands of veh/km, the
        length of its vehicles, not a queue (Wildau's twelve densest were stubs and short
        links, the queues behind them out of the figure)."""
        have = self.all_edges
        if chosen:
            missing = [e for e in chosen if e not in have]
            if missing:
                shown = ", ".join(have[:20]) + (", ..." if len(have) > 20 else "")
                raise UserError(f"--edges: edge {missing[0]!r} is not in run {self.run_id} (has: {shown})")
            return EdgeSelection(list(chosen), "the edges given with --edges")
        observed = [e for e in self.manifest.get("observed_edges") or [] if e in have]
        if observed:
            return EdgeSelection(observed, "the scenario's observed edges")
        if len(have) <= top:
            return EdgeSelection(have, "every edge")
        by = [ref] if ref in self.manifest["models"] else self.manifest["models"]
        geometry = self.edge_store.read(by[:1], None, ["edge", "length", "lanes"]).groupby("edge", sort=False).first()
        mean = self.edge_store.mean_density(by) / geometry["lanes"].reindex(self.all_edges).clip(lower=1)
        long = set(geometry.index[geometry["length"] >= self.manifest.get("effective_length", 0.0)])
        whole = len(long) >= top and len(long) < len(have)
        ranked = analysis.edges_by_mean(mean.loc[[e for e in mean.index if e in long]] if whole else mean)
        among = f" among the {len(long)} at least one vehicle long" if whole else ""
        return EdgeSelection(ranked[:top], f"the {top} of {len(have)} edges with the largest mean "
                                           f"{' and '.join(by) if len(by) < 3 else 'all-model'} density per "
                                           f"lane{among}")

    def aggregated(self, models: list[str], edges: list[str], period: float) -> pd.DataFrame:
        """The run's series for these models and edges, aggregated to ``period`` seconds."""
        every = len(edges) == len(self.all_edges) and set(edges) == set(self.all_edges)
        return self.edge_store.aggregated(models, None if every else edges, period)


def markdown_table(df: pd.DataFrame, digits: int = 1) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, row in df.iterrows():
        cells = [f"{v:.{digits}f}" if isinstance(v, float) and v == v else ("–" if isinstance(v, float) else str(v))
                 for v in row]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class CompareResult:
    folder: Path
    metrics: pd.DataFrame
    network: pd.DataFrame
    travel_times: pd.DataFrame
    selection: EdgeSelection
    figures: list[Path]
    heatmaps: list[Path]
    failed: list[str]  # a line per model that failed in the run


def failed_note(run: "Run") -> str:
    """The failed models, for a figure's title and a table's last line ('' if none)."""
    return f"; failed, no results: {', '.join(run.failed)}" if run.failed else ""


def compare(run: Run, agg: float, ref: str | None, models, threshold: float, edges=None,
            top: int = TOP_EDGES, until_gridlock: bool = False) -> CompareResult:
    """``ref`` None: the scenario's reference model. Metrics and the density figure cover
    the selected edges (see ``Run.edges``); the network figures and the heat map every edge.
    ``until_gridlock``: only the periods that end before the first vehicle of any model's
    deadlock stopped (``standstills``); the whole run if none deadlocked."""
    if not 0 <= threshold < math.inf:  # nan too
        raise UserError(f"--threshold {threshold:g}: must be a number >= 0 (veh/km)")
    models = run.models(models)
    if ref is None and run.reference not in models:
        raise UserError(f"the scenario's reference model {run.reference!r} is not among the compared models "
                        f"({', '.join(models)}): choose one with --ref")
    ref = ref or run.reference
    if ref not in models:
        raise UserError(f"--ref: reference model {ref!r} is not among the compared models ({', '.join(models)})")
    selection = run.edges(edges, ref, top)
    every_edge, window, per_edge, network = network_table(run, agg, ref, models, threshold, until_gridlock)
    aggregated = every_edge[every_edge["edge"].isin(selection.edges)]
    metrics = per_edge[per_edge["edge"].isin(selection.edges)].reset_index(drop=True)
    travel = analysis.route_travel_times(read_trips(run, models))
    final = run.folder / (output_name("compare", agg, ref, run.reference, edges, threshold)
                          + ("-until-gridlock" if until_gridlock else ""))
    metrics.insert(0, "reference", ref)
    failed = run.failed_lines() + run.gridlock_lines(window if until_gridlock else None)
    with staging.replacing(final) as out:
        metrics.to_csv(out / "metrics.csv", index=False, float_format="%.3f")
        (out / "metrics.md").write_text(markdown_table(metrics) + "".join(f"\n{line}\n" for line in failed))
        per_edge[["model", "edge", "rmse", "bias", "peak"]].to_csv(out / "edge_errors.csv", index=False,
                                                                   float_format="%.3f")
        network.to_csv(out / "network.csv", index=False, float_format="%.3f")
        (out / "network.md").write_text(markdown_table(network) + "".join(f"\n{line}\n" for line in failed))
        travel.to_csv(out / "travel_times.csv", index=False, float_format="%.2f")
        where = f"{run.manifest['scenario']} (preset {run.manifest['preset']}, seed {run.manifest['seed']})"
        title = f"{where}: {agg / 60:g}-minute link density, reference {ref}; edges: {selection.reason}{failed_note(run)}"
        if window is not None:
            title += f"; until the first deadlock, {window:g} s"
        figures = plots.density_evolution(aggregated, selection.edges, models, ref, threshold, title, out / "density")
        order = analysis.edges_by_density(every_edge, [ref])
        heat_title = f"{where}: {agg / 60:g}-minute density of every edge, and its difference to {ref}{failed_note(run)}"
        heatmaps = plots.density_heatmap(every_edge, order, models, ref, heat_title, out / "heatmap")
    return CompareResult(final, metrics, network, travel, selection, moved(figures, out, final),
                         moved(heatmaps, out, final), failed)


def network_table(run: Run, agg: float, ref: str, models, threshold: float, until_gridlock: bool = False):
    """(every edge's series aggregated to ``agg``, the window before the first deadlock or
    None, every edge's density metrics, the network table) of ``compare``."""
    every_edge = run.aggregated(models, run.all_edges, agg)
    window = run.until_gridlock(agg) if until_gridlock else None
    if window is not None:
        every_edge = every_edge[every_edge["end"] <= window + 1e-9]
    per_edge = analysis.density_metrics(every_edge, ref, threshold)
    return every_edge, window, per_edge, analysis.network_metrics(every_edge, per_edge, ref)


def output_name(kind: str, agg: float, ref: str, default_ref: str, edges, threshold: float | None = None) -> str:
    """The output folder's name, from every option that changes its content, so another
    choice never silently replaces it: ``compare-300s-t60``, ``compare-300s-t60-ref-lwr``,
    ``fd-60s-edges-<hash>`` (metrics.csv names the edges)."""
    name = f"{kind}-{agg:g}s" + (f"-t{threshold:g}" if threshold is not None else "")
    if ref != default_ref:
        name += f"-ref-{ref}"
    return name + edges_tag(edges)


def edges_tag(edges) -> str:
    """``-edges-<hash>`` for edges chosen by hand (their order counts), else nothing."""
    return "-edges-" + hashlib.sha256(",".join(edges).encode()).hexdigest()[:8] if edges else ""


def moved(paths: list[Path], tmp: Path, final: Path) -> list[Path]:
    """Where files written into ``tmp`` are once it became ``final``."""
    return [final / p.relative_to(tmp) for p in paths]


def read_trips(run: Run, models) -> pd.DataFrame:
    """model, route, duration, finished for every trip in each model's tripinfo.

    Every model's tripinfo must list every departure exactly once (vehicles never
    inserted as unfinished, see ``models.tripinfo``), so the travel-time tables compare
    one population; a file that does not is damaged, and an error names it."""
    path = run.folder / store.DEPARTURES
    try:
        routes = pd.read_csv(path, usecols=["id", "route"], dtype=str).set_index("id")["route"]
    except (OSError, ValueError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise UserError(f"{path}: not a readable departures table: {str(exc).splitlines()[0]}") from None
    store.verify(run.folder, run.manifest, store.DEPARTURES)
    rows = []
    for model in models:
        trips = _trips(run.folder / model / TRIPINFO)
        ids = [t[0] for t in trips]
        if len(set(ids)) != len(ids) or set(ids) != set(routes.index):
            raise UserError(f"{run.folder / model / TRIPINFO}: lists {len(set(ids))} distinct vehicles "
                            f"({len(ids)} rows), not the {len(routes)} departures of departures.csv")
        store.verify(run.folder, run.manifest, f"{model}/{TRIPINFO}")
        rows += [(model, routes[vid], duration, finished) for vid, duration, finished in trips]
    return pd.DataFrame(rows, columns=["model", "route", "duration", "finished"])


def _trips(path: Path) -> list[tuple[str, float, bool]]:
    """(id, duration, finished) of each ``<tripinfo>``; a damaged file is a UserError."""
    try:
        trips = []
        for trip in ET.parse(path).getroot().iter("tripinfo"):
            duration, arrival = float(trip.get("duration", "-1")), float(trip.get("arrival", "-1"))
            if not math.isfinite(duration) or not math.isfinite(arrival):
                raise ValueError(f"trip {trip.get('id')}: duration or arrival is not a number")
            trips.append((trip.get("id"), duration, arrival >= 0))
        return trips
    except (OSError, ET.ParseError, ValueError) as exc:
        raise UserError(f"{path}: not a readable tripinfo file: {exc}") from None


@dataclass(frozen=True)
class SweepRuns:
    """The published runs of a sweep folder, one per (seed, preset), and the pairs that are
    not (failed, or not run yet)."""

    folder: Path
    runs: list[Run]
    missing: list[str]

    @classmethod
    def load(cls, folder: Path) -> "SweepRuns":
        _, tasks = sweep_plan.read_plan(folder)
        names = list(dict.fromkeys(task.split("/")[0] for task in tasks))  # s<seed>-<preset>
        published = [name for name in names if (Path(folder) / name / store.MANIFEST).is_file()]
        runs = sorted((Run.load(Path(folder) / name) for name in published),
                      key=lambda r: (r.manifest["preset"], r.manifest["seed"]))
        if not runs:
            raise UserError(f"{folder}: no completed run in this sweep yet (liftbench sweep --resume {folder})")
        return cls(Path(folder), runs, [name for name in names if name not in published])

    @property
    def presets(self) -> list[str]:
        return list(dict.fromkeys(r.manifest["preset"] for r in self.runs))

    def series(self, run: Run, model: str) -> str:
        """A model's name, with the run's preset when the sweep has several."""
        return model if len(self.presets) == 1 else f"{model} [{run.manifest['preset']}]"
