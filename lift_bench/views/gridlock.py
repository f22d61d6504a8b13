"""Where a run's SUMO models deadlocked: a map of the network with the vehicles that stood
still for good at the horizon (``standstills``), one panel per model that deadlocked.

Edges are drawn from the net's own shapes, grey; an edge holding deadlocked vehicles is red,
its width by their number; the junctions they wait at are circles, their area by it, the
five with the most listed in the corner (a deadlock is dense: labels on the map would
cover each other).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import sumolib

from .. import staging, standstills
from ..evaluate import Run
from ..plots import save
from ..sumo_tools import road_edges

NAMED = 5


def _draw(ax, shapes: dict, junctions: dict, summary: dict) -> None:
    """The network grey, the edges with deadlocked vehicles red (wider for more), circles
    at the junctions they wait at (area by their number)."""
    for shape in shapes.values():
        xs, ys = zip(*shape)
        ax.plot(xs, ys, color="0.8", lw=0.6, zorder=1)
    for edge, count in summary["edges"].items():
        if edge in shapes:
            xs, ys = zip(*shapes[edge])
            ax.plot(xs, ys, color="tab:red", lw=1.0 + min(count, 20) * 0.4, zorder=2)
    for junction, count in summary["junctions"].items():
        if junction in junctions:
            x, y = junctions[junction]
            ax.scatter([x], [y], s=12 + 30 * count ** 0.5, facecolors="none", edgecolors="tab:red", zorder=3)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def gridlock_map(run: Run) -> tuple[Path, list[Path]]:
    """``RUN_DIR/gridlock/gridlock.png/.svg`` (nothing if no model deadlocked): (folder, figures)."""
    final = run.folder / "gridlock"
    models = list(run.gridlock)
    if not models:
        return final, []
    net = sumolib.net.readNet(str(run.net))
    junctions = {j.getID(): j.getCoord() for j in net.getNodes()}
    shapes = {e.getID(): e.getShape() for e in road_edges(net)}
    with staging.replacing(final) as out:
        fig, axes = plt.subplots(len(models), 2, figsize=(15, 7.5 * len(models)), squeeze=False)
        for (whole, zoom), model in zip(axes, models):
            rows = standstills.read(run.folder / model / standstills.STANDSTILLS)
            summary = standstills.summary(rows) or run.gridlock[model]
            for ax in (whole, zoom):
                _draw(ax, shapes, junctions, summary)
            stuck = [xy for edge in summary["edges"] if edge in shapes for xy in shapes[edge]]
            if stuck:
                xs, ys = zip(*stuck)
                pad = 0.15 * max(max(xs) - min(xs), max(ys) - min(ys), 100.0)
                zoom.set_xlim(min(xs) - pad, max(xs) + pad)
                zoom.set_ylim(min(ys) - pad, max(ys) + pad)
            most = list(summary["junctions"].items())[:NAMED]
            zoom.text(0.02, 0.02, "most at junction\n" + "\n".join(f"{j}: {n}" for j, n in most),
                      transform=zoom.transAxes, fontsize=8, va="bottom", bbox={"fc": "white", "ec": "0.7"})
            whole.set_title(f"{model}: {summary['vehicles']} vehicle(s) standing still > {standstills.DEADLOCK:g} s "
                            f"at the horizon, the first since {summary['since_s']:g} s", fontsize=10)
            zoom.set_title("the same, where they stand", fontsize=10)
        fig.suptitle(f"{run.manifest['scenario']}: where the SUMO models deadlocked (teleporting off)", fontsize=11)
        fig.tight_layout()
        figures = save(fig, out / "gridlock")
    return final, [final / p.name for p in figures]
