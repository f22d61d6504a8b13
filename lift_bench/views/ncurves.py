"""Cumulative vehicle counts (N-curves) at the upstream and downstream end of edges.

U(t) counts the vehicles that came onto the edge by t (crossed the stop line upstream, or
departed on it), D(t) those that went off it (crossed its stop line, or arrived). At any
time the vertical gap U - D is the vehicles on the edge (and on the junction just upstream
of it); the horizontal gap between U and D at one count is a vehicle's time on it (first in,
first out). Counts come at vehicle resolution from each model's stays (``models.stays``; SUMO's
exit times, LIFT's own records). The lwr model is a fluid and has no vehicles: its counts
come from its edgeData, exact at every 60 s period end and fractions of vehicles.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .. import edgedata, staging
from ..evaluate import edges_tag
from ..errors import UserError
from ..models import FLUIDS, edgedata_file, stays
from ..plots import panel_grid, save, style

FLOWS = {"upstream": ("departed", "entered"), "downstream": ("arrived", "left")}


def counts(edgedata_file: Path, edges) -> pd.DataFrame:
    """Per edge and period end: the cumulative counts ``upstream`` (U) and ``downstream``
    (D), starting from 0 at the first period's begin."""
    raw = edgedata.counts(edgedata_file, edges)
    periods = sorted(set(zip(raw["begin"], raw["end"])))
    first = periods[0][0] if periods else 0.0
    grid = pd.MultiIndex.from_product([list(edges), [e for _, e in periods]], names=["edge", "time"]).to_frame(index=False)
    raw = raw.assign(time=raw["end"], **{side: raw[list(keys)].sum(axis=1) for side, keys in FLOWS.items()})
    flows = grid.merge(raw[["edge", "time", *FLOWS]], on=["edge", "time"], how="left").fillna(0.0)
    start = pd.DataFrame({"edge": list(edges), "time": first, "upstream": 0.0, "downstream": 0.0})
    out = pd.concat([start, flows], ignore_index=True)
    out["order"] = out["edge"].map({e: i for i, e in enumerate(edges)})
    out = out.sort_values(["order", "time"], kind="stable").drop(columns="order").reset_index(drop=True)
    out[list(FLOWS)] = out.groupby("edge", sort=False)[list(FLOWS)].cumsum()
    return out


def stay_counts(file: Path, edges, horizon: float) -> pd.DataFrame:
    """U and D of each edge at every time a vehicle came onto or left it, from 0 at time 0
    to the horizon."""
    table = stays.read(file, edges)
    frames = []
    for edge in edges:
        sub = table[table["edge"] == edge]
        ins = np.sort(sub["in"].to_numpy(dtype=float))
        outs = np.sort(sub["out"].dropna().to_numpy(dtype=float))
        times = np.unique(np.concatenate([[0.0], ins, outs, [horizon]]))
        frames.append(pd.DataFrame({"edge": edge, "time": times,
                                    "upstream": np.searchsorted(ins, times, side="right").astype(float),
                                    "downstream": np.searchsorted(outs, times, side="right").astype(float)}))
    return pd.concat(frames, ignore_index=True)


def largest_queue(curves: pd.DataFrame) -> tuple[float, float]:
    """(vehicles, time) at the most vehicles on the edge, U - D."""
    on = (curves["upstream"] - curves["downstream"]).to_numpy()
    i = int(np.argmax(on))
    return float(on[i]), float(curves["time"].iloc[i])


def draw(curves: dict[str, pd.DataFrame], edges, ref: str, title: str, stem: Path) -> list[Path]:
    """One axis per edge: U solid and D dashed for every model, the reference bold; each
    model's label gives its largest number of vehicles on the edge and when. The curves
    are drawn oblique, less a background count q0 t (q0: the reference's mean inflow on the
    edge), so that gaps of a few vehicles show on counts of thousands; a gap between U and
    D is unchanged by it."""
    import matplotlib.pyplot as plt

    models = [ref, *(m for m in curves if m != ref)] if ref in curves else list(curves)
    rows, cols = panel_grid(len(edges))
    fig, axes = plt.subplots(rows, cols, figsize=(6.5 * cols, 2.8 * rows + 0.8), sharex=True, squeeze=False)
    for ax, edge in zip(axes.flat, edges):
        base = curves[ref if ref in curves else models[0]]
        base = base[base["edge"] == edge]
        q0 = float(base["upstream"].iloc[-1] / (base["time"].iloc[-1] - base["time"].iloc[0]))
        for i, model in enumerate(models):
            c = curves[model][curves[model]["edge"] == edge]
            queue, at = largest_queue(c)
            lw = 2.8 if model == ref else 1.3
            colour = style(model, i)["color"]
            t = c["time"].to_numpy()
            ax.plot(t / 60.0, c["upstream"] - q0 * t, color=colour, lw=lw, drawstyle="steps-post",
                    label=f"{model}: up to {queue:.0f} on it ({at / 60:.0f} min)")
            ax.plot(t / 60.0, c["downstream"] - q0 * t, color=colour, lw=lw, ls="--", drawstyle="steps-post")
            if model == ref:
                row = c[c["time"] == at].iloc[0]
                ax.annotate("", xy=(at / 60.0, row["downstream"] - q0 * at), xytext=(at / 60.0, row["upstream"] - q0 * at),
                            arrowprops={"arrowstyle": "<->", "color": "grey"})
        ax.set_title(f"{edge}  (less {q0 * 3600:.0f} veh/h x t)", loc="left", fontsize=10, fontweight="bold")
        ax.set_ylabel("vehicles, oblique")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", frameon=False)
    for ax in axes.flat[len(edges):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time (min)")
    fig.suptitle(title + "\nsolid: upstream end (in), dashed: downstream end (out); arrow: the reference's "
                 "largest number on the edge", fontsize=10)
    fig.tight_layout()  # it keeps the title and every label inside: no second layout pass per file
    return save(fig, stem, tight=False)


def ncurves(run, edges, models, ref: str | None) -> tuple[Path, list[Path]]:
    """Write ``RUN_DIR/ncurves[-edges-<hash>]/`` with ncurves.csv (model, edge, time,
    upstream, downstream) and the figure; return the folder and figures."""
    models = run.models(models)
    ref = ref or run.reference
    selection = run.edges(edges, ref)
    horizon = run.manifest["horizon_s"]
    for m in models:
        if m not in FLUIDS and not stays.path(run.folder / m).is_file():
            raise UserError(f"{stays.path(run.folder / m)}: missing: the run folder is damaged (every model but "
                            f"{', '.join(FLUIDS)} writes it)")
    curves = {m: counts(edgedata_file(run.folder / m), selection.edges) if m in FLUIDS
              else stay_counts(stays.path(run.folder / m), selection.edges, horizon) for m in models}
    final = run.folder / f"ncurves{edges_tag(edges)}"
    with staging.replacing(final) as out:
        table = pd.concat([c.assign(model=m) for m, c in curves.items()], ignore_index=True)
        table[["model", "edge", "time", "upstream", "downstream"]].to_csv(out / "ncurves.csv", index=False,
                                                                          float_format="%.3f")
        title = f"{run.manifest['scenario']}: cumulative counts per edge (edges: {selection.reason})"
        figures = draw(curves, selection.edges, ref, title, out / "ncurves")
    return final, [final / p.name for p in figures]
