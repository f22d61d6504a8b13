"""The time-space diagram of a route: time on x, distance along the route on y, density as
colour, one panel per model on one shared scale, and each model's difference to the
reference beside it.

Edges are drawn at their true lengths, one after another along the route; the internal
lanes of the junctions between them are thin grey bands (no edge data is measured on them).
A queue that spills back shows as a dark region growing downwards in y over time. With
trajectories (``views.trajectories``), micro's and LIFT's vehicles are drawn over their
density, at most ``MAX_PATHS`` per panel (every k-th, in order of arrival on the route).
"""

from __future__ import annotations

import csv
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd

from .. import measures, staging
from ..errors import UserError
from ..plots import save
from ..sumo_tools import internal_path, road_movements
from .route import Route


MAX_PATHS = 400


def main_route(departures: Path) -> tuple[str, ...]:
    """The route the most vehicles take (ties: the longer, then the first in the file)."""
    with open(departures, newline="") as fh:
        counts = Counter(tuple(row["edges"].split()) for row in csv.DictReader(fh))
    return max(counts, key=lambda r: (counts[r], len(r)))


def route_geometry(net_file: Path, edges) -> Route:
    """Positions of ``edges`` along the route: each edge's length, and between two of them
    the length of the junction's internal lane (0 where there is none)."""
    import sumolib

    net = sumolib.net.readNet(str(net_file), withInternal=True)
    starts, ends, position = [], [], 0.0
    for i, edge_id in enumerate(edges):
        if not net.hasEdge(edge_id):
            raise UserError(f"--route: edge {edge_id!r} is not in the run's network ({net_file})")
        edge = net.getEdge(edge_id)
        if i:
            position += _internal_length(net, net.getEdge(edges[i - 1]), edge, net_file)
        starts.append(position)
        position += edge.getLength()
        ends.append(position)
    return Route(tuple(edges), tuple(starts), tuple(ends))


def _internal_length(net, a, b, net_file: Path) -> float:
    """The internal path from ``a`` to ``b``, by the connection LIFT takes (its lowest lane)."""
    for target, connections in road_movements(a):
        if target.getID() == b.getID():
            return internal_path(net, min(connections, key=lambda c: c.getFromLane().getIndex()))[0]
    raise UserError(f"--route: the run's network ({net_file}) has no connection from {a.getID()} to {b.getID()}")


def density_matrix(table: pd.DataFrame, model: str, route: Route) -> tuple[np.ndarray, np.ndarray]:
    """(interval boundaries in s, density [edge along the route x interval]) of one model,
    straight from its edge series."""
    sub = table[(table["model"] == model) & table["edge"].isin(route.edges)]
    wide = sub.pivot_table(index="edge", columns="begin", values="density", sort=False)
    wide = wide.reindex(index=list(route.edges)).sort_index(axis=1)
    begins = wide.columns.to_numpy(dtype=float)
    ends = sub.drop_duplicates("begin").set_index("begin")["end"].reindex(begins).to_numpy(dtype=float)
    return np.append(begins, ends[-1]), wide.to_numpy(dtype=float)


# at most this many edge names on the y axis: a city route has dozens, many of them stubs
MAX_LABELS = 24


def labelled(route: Route) -> list[int]:
    """The edges whose names the y axis shows: every one on a route of few edges, else, in
    order, those whose middle is at least 1 / MAX_LABELS of the route from the last shown
    (the names of 0.2 m stubs would print over each other)."""
    middles = [(s + e) / 2 for s, e in zip(route.starts, route.ends)]
    if len(middles) <= MAX_LABELS:
        return list(range(len(middles)))
    gap = (route.ends[-1] - route.starts[0]) / MAX_LABELS
    shown = [0]
    for i, y in enumerate(middles[1:], 1):
        if y - middles[shown[-1]] >= gap:
            shown.append(i)
    return shown


def route_words(route: Route) -> str:
    """The route in a title: its edges, or, where there are many, its ends and size."""
    if len(route.edges) <= 6:
        return " ".join(route.edges)
    return f"{route.edges[0]} to {route.edges[-1]} ({len(route.edges)} edges, {route.ends[-1] / 1000:.2f} km)"


def draw(table: pd.DataFrame, route: Route, models, ref: str, title: str, stem: Path,
         paths: dict | None = None, jam: float | None = None) -> list[Path]:
    """One row per model (reference first): its density, with its vehicles' ``paths`` over
    it where given (model -> list of (time, distance) arrays), and (but for the reference)
    its difference to the reference, red where it is denser. ``jam``: the route's highest
    jam density (veh/km, its lanes counted), where the colour scale ends: SUMO counts a
    vehicle on every edge it overlaps, so a stub of 0.2 m shows thousands of veh/km, which
    would leave every queue of a city route the colour of an empty road."""
    import matplotlib.pyplot as plt

    models = [ref, *(m for m in models if m != ref)] if ref in models else list(models)
    matrices = {m: density_matrix(table, m, route) for m in models}
    vmax = max(float(np.nanmax(d)) for _, d in matrices.values()) or 1.0
    clipped = jam is not None and vmax > jam
    vmax = min(vmax, jam) if clipped else vmax
    diff_max = max((float(np.nanmax(np.abs(matrices[m][1] - matrices[ref][1]))) for m in models if m != ref
                    and ref in matrices), default=1.0) or 1.0
    diff_max = min(diff_max, vmax) if clipped else diff_max
    shown = labelled(route)
    rows = len(models)
    fig, axes = plt.subplots(rows, 2, figsize=(12.5, 2.3 * rows + 1.0), sharex=True, sharey=True, squeeze=False)
    y_bounds = [(s, e) for s, e in zip(route.starts, route.ends)]
    for row, model in enumerate(models):
        times, density = matrices[model]
        panels = [(axes[row][0], density, "viridis_r", 0.0, vmax, f"{model}" + (" (reference)" if model == ref else ""))]
        if model != ref and ref in matrices:
            panels.append((axes[row][1], density - matrices[ref][1], "RdBu_r", -diff_max, diff_max, f"{model} - {ref}"))
        else:
            axes[row][1].set_visible(False)
        for ax, values, cmap, lo, hi, label in panels:
            for (y0, y1), cells in zip(y_bounds, values):
                mesh = ax.pcolormesh(times / 60.0, [y0, y1], cells[np.newaxis, :], cmap=cmap, vmin=lo, vmax=hi,
                                     shading="flat")
            for (_, y1), (y0, _) in zip(y_bounds, y_bounds[1:]):
                if y0 > y1:
                    ax.axhspan(y1, y0, color="lightgrey", lw=0)
            if ax is axes[row][0] and paths and paths.get(model):
                label += _draw_paths(ax, paths[model])
            ax.set_title(label, loc="left", fontsize=10, fontweight="bold")
            ax.set_ylabel("along the route")
            ax.set_yticks([sum(y_bounds[i]) / 2 for i in shown], [route.edges[i] for i in shown], fontsize=7)
            fig.colorbar(mesh, ax=ax, label="veh/km" if cmap != "RdBu_r" else "difference (veh/km)", pad=0.01,
                         extend=("both" if cmap == "RdBu_r" else "max") if clipped else "neither")
    for ax in axes[-1]:
        ax.set_xlabel("time (min)")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()  # it keeps the title and every label inside: no second layout pass per file
    return save(fig, stem, tight=False)


def _draw_paths(ax, paths: list) -> str:
    """Draw every k-th of ``paths`` (at most MAX_PATHS); return what the title says of them."""
    ordered = sorted(paths, key=lambda p: p[0, 0])
    k = -(-len(ordered) // MAX_PATHS)
    for path in ordered[::k]:
        ax.plot(path[:, 0] / 60.0, path[:, 1], color="black", lw=0.35, alpha=0.55)
    return f", {len(ordered[::k])} vehicles" + (f" (every {k}th)" if k > 1 else "")


def timespace(run, route_edges, models, ref: str | None, agg: float,
              trajectories: bool = False) -> tuple[Path, list[Path], list[str]]:
    """Write ``RUN_DIR/timespace-<agg>s-<route>[-trajectories]/`` with the figure and the
    matrices (timespace.csv: model, edge, begin, end, density); return the folder, the
    figures and notes (a model whose trajectories the run did not record)."""
    measures.check_period(agg, run.manifest["base_period_s"], "--agg")
    models = run.models(models)
    ref = ref or run.reference
    edges = tuple(route_edges) if route_edges else main_route(run.folder / "scenario" / "departures.csv")
    route = route_geometry(run.net, edges)
    agg_table = run.aggregated(models, list(route.edges), agg)
    label = f"{edges[0]}-{edges[-1]}" + ("-trajectories" if trajectories else "")
    paths, notes = vehicle_paths(run, route, models) if trajectories else ({}, [])
    final = run.folder / f"timespace-{agg:g}s-{label}"
    with staging.replacing(final) as out:
        agg_table[["model", "edge", "begin", "end", "density"]].to_csv(out / "timespace.csv", index=False,
                                                                        float_format="%.3f")
        title = (f"{run.manifest['scenario']}: {agg / 60:g}-minute density along the route {route_words(route)} "
                 f"(y: distance from its start; grey: junctions)")
        jam = 1000.0 / run.manifest["effective_length"] * float(agg_table["lanes"].max())
        figures = draw(agg_table, route, models, ref, title, out / "timespace", paths, jam)
    return final, [final / p.name for p in figures], notes


def vehicle_paths(run, route: Route, models) -> tuple[dict, list[str]]:
    """The trajectories of the chosen models that have them: micro's FCD (if the run
    recorded it) and LIFT's stays."""
    from ..models import FCD, stays
    from .trajectories import fcd_paths, lift_paths

    paths, notes = {}, []
    if "micro" in models:
        if (run.folder / "micro" / FCD).is_file():
            paths["micro"] = fcd_paths(run.folder / "micro" / FCD, route)
        else:
            notes.append(f"micro: run {run.run_id} has no {FCD} (record it with: liftbench run ... --trajectories)")
    if "lift" in models:
        paths["lift"] = lift_paths(stays.path(run.folder / "lift"), run.net, run.manifest["effective_length"], route,
                                   run.manifest["horizon_s"])
    return paths, notes
