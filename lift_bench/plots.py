"""Figures: density evolution per edge (the paper's Figure 8) and flow-density scatters."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
# Titles at a fixed height over their axes: matplotlib's automatic placement (to clear tick
# labels on top, which no figure here has) measures every panel's ticks at each draw, a
# fifth of the fd figures' time.
matplotlib.rcParams["axes.titley"] = 1.0
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .analysis import FundamentalDiagram  # noqa: E402

MODEL_STYLE = {
    "micro": {"color": "black"},
    "micro-twin": {"color": "tab:gray"},
    "meso": {"color": "tab:orange"},
    "meso-ltm": {"color": "tab:green"},
    "lift": {"color": "tab:blue"},
    "lwr": {"color": "tab:purple"},
    "uxsim": {"color": "tab:red"},
}
_EXTRA = ["tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray"]


def style(model: str, index: int) -> dict:
    return MODEL_STYLE.get(model, {"color": _EXTRA[index % len(_EXTRA)]})


def panel_grid(n: int):
    """(rows, columns) for ``n`` panels of a page-wide figure: one column up to three, else two."""
    cols = 1 if n <= 3 else 2
    return math.ceil(n / cols), cols


def save(fig, stem: Path, formats=("png", "svg"), tight: bool = True, close: bool = True) -> list[Path]:
    """``fig`` in each format, then closed (unless ``close`` is False); ``tight`` crops to
    what is drawn (one more layout pass per format: leave it off for a figure whose layout
    already keeps everything inside)."""
    paths = []
    for ext in formats:
        path = stem.with_suffix(f".{ext}")
        fig.savefig(path, dpi=150 if ext == "png" else None, bbox_inches="tight" if tight else None)
        paths.append(path)
    if close:
        plt.close(fig)
    return paths


def density_evolution(agg: pd.DataFrame, edges, models, ref: str, threshold: float, title: str, stem: Path):
    """One panel per edge: density over time, one line per model, the reference bold and
    underneath, so a model that matches it shows as a line with a black edge."""
    labels = [m + (" (reference)" if m == ref else "") for m in models] + [f"threshold {threshold:g} veh/km"]
    fig, axes, ncol = _density_panels(edges, max(agg["density"].max() * 1.08, threshold * 1.2), threshold, labels)
    for ax, edge in zip(axes.flat, edges):
        sub = agg[agg["edge"] == edge]
        for i, model in enumerate(models):
            s = sub[sub["model"] == model].sort_values("begin")
            t = (s["begin"] + s["end"]) / 2 / 60.0
            is_ref = model == ref
            ax.plot(t, s["density"], label=model + (" (reference)" if is_ref else ""),
                    lw=3.2 if is_ref else 1.4, zorder=2 if is_ref else 3, **style(model, i))
    return _finish_density(fig, axes, ncol, [(plt.Line2D([], [], color="grey", ls="--", lw=0.9),
                                        f"threshold {threshold:g} veh/km")], title, stem)


def density_bands(bands: pd.DataFrame, edges, series, ref: str, threshold: float, title: str, stem: Path):
    """One panel per edge: per series (a model, or a model under a preset), the mean
    density over seeds as a line and the band between the 5th and 95th percentile of the
    seeds as a shaded area; the reference drawn bold and underneath, as in
    ``density_evolution``. Where two bands overlap, the seeds do not tell the models apart."""
    labels = [n + (" (reference)" if n.split(" [")[0] == ref else "") for n in series] + ["5-95 % of seeds"]
    fig, axes, ncol = _density_panels(edges, max(bands["high"].max() * 1.08, threshold * 1.2), threshold, labels)
    for ax, edge in zip(axes.flat, edges):
        sub = bands[bands["edge"] == edge]
        for i, name in enumerate(series):
            s = sub[sub["series"] == name].sort_values("begin")
            t = (s["begin"] + s["end"]) / 2 / 60.0
            model = name.split(" [")[0]  # "lift [calibrated]": lift under that preset
            is_ref = model == ref
            colour = style(model, i)["color"] if model == name else plt.cm.tab10(i % 10)
            ax.fill_between(t, s["low"], s["high"], color=colour, alpha=0.18 if not is_ref else 0.12, lw=0,
                            zorder=1 if is_ref else 2)
            ax.plot(t, s["mean"], color=colour, label=name + (" (reference)" if is_ref else ""),
                    lw=3.0 if is_ref else 1.4, zorder=2 if is_ref else 3)
    return _finish_density(fig, axes, ncol, [(plt.Rectangle((0, 0), 1, 1, color="grey", alpha=0.25), "5-95 % of seeds")],
                           title, stem)


def _density_panels(edges, ymax: float, threshold: float, legend_labels: list[str]):
    """The panels of a density figure, one per edge: title, axis, the threshold dashed; laid
    out by fixed margins (inches), room on top for the title and a legend of
    ``legend_labels``. Returns (figure, axes, the legend's columns)."""
    rows, cols = panel_grid(len(edges))
    width = 6.5 * cols
    legend_rows, ncol = _legend_rows(legend_labels, width - 0.4)
    top = 0.6 + 0.27 * legend_rows
    left, right, bottom, panel_h, gap_x, gap_y = 0.75, 0.2, 0.5, 1.95, 0.85, 0.4
    height = top + bottom + rows * panel_h + (rows - 1) * gap_y
    fig, axes = plt.subplots(rows, cols, figsize=(width, height), sharex=True, squeeze=False)
    fixed_margins(fig, rows, cols, left, right, bottom, top, gap_x, gap_y)
    for ax, edge in zip(axes.flat, edges):
        ax.axhline(threshold, color="grey", ls="--", lw=0.9, zorder=1)
        ax.set_title(edge, loc="left", fontsize=10, fontweight="bold")
        ax.set_ylim(0, ymax)
        ax.set_ylabel("density (veh/km)")
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(edges):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time (min)")
    if len(axes) > 1 and len(edges) % len(axes[0]):  # the last panel above an empty one gets the time axis
        axes[-2][-1].xaxis.set_tick_params(labelbottom=True)
        axes[-2][-1].set_xlabel("time (min)")
    return fig, axes, ncol


def _text_width(text: str, fontsize: float) -> float:
    """About how wide ``text`` is drawn (inches): 0.007 in per character and point of the
    font, the fixed layouts' estimate of a label's room."""
    return 0.007 * fontsize * len(text)


def _title_size(fig, title: str, size: float = 11.0) -> float:
    """The font size at which ``title`` fits the figure's width (``_text_width``), at most
    ``size``, at least 7: a city run's title (a long scenario name, why its edges) ran off
    both sides at 11."""
    return max(7.0, min(size, 0.97 * fig.get_size_inches()[0] / _text_width(title, 1.0)))


def _legend_rows(labels: list[str], width: float) -> tuple[int, int]:
    """(rows, columns) of a figure legend of ``labels`` in ``width`` inches: one row where
    the entries fit side by side (an entry: its handle and its text at font size 10), else
    as many columns of the widest entry as fit."""
    widths = [0.55 + _text_width(label, 10) for label in labels]
    if sum(widths) <= width:
        return 1, max(1, len(labels))
    ncol = max(1, int(width // max(widths)))
    return math.ceil(len(labels) / ncol), ncol


def fixed_margins(fig, rows: int, cols: int, left: float, right: float, bottom: float, top: float, gap_x: float,
                  gap_y: float) -> None:
    """Place a grid of panels by margins and gaps in inches: no layout pass at drawing time
    (``tight_layout``, ``bbox_inches="tight"`` and the constrained layout each measure every
    tick label, the most of a many-panel figure's time)."""
    width, height = fig.get_size_inches()
    panel_w = (width - left - right - gap_x * (cols - 1)) / cols
    panel_h = (height - bottom - top - gap_y * (rows - 1)) / rows
    fig.subplots_adjust(left=left / width, right=1 - right / width, bottom=bottom / height, top=1 - top / height,
                        wspace=gap_x / panel_w, hspace=gap_y / panel_h)


def _finish_density(fig, axes, ncol: int, extra, title: str, stem: Path):
    """One legend for all panels (the first panel's lines and the ``extra`` (handle, label)
    pairs) under the title, and the files."""
    handles, labels = axes.flat[0].get_legend_handles_labels()
    for handle, label in extra:
        handles.append(handle)
        labels.append(label)
    height = fig.get_size_inches()[1]
    fig.legend(handles, labels, loc="upper center", ncol=ncol, frameon=False, bbox_to_anchor=(0.5, 1 - 0.33 / height))
    fig.suptitle(title, y=1 - 0.08 / height, va="top", fontsize=_title_size(fig, title))
    return save(fig, stem, tight=False)


def fd_scatters(states: pd.DataFrame, edges, fds: dict[str, FundamentalDiagram], figures) -> list[Path]:
    """Per edge one panel (three or four in a row): the FD envelope and the (k, q) states of
    some models; one figure per entry of ``figures`` ((models, title, stem, formats)).

    The panels are drawn once and each entry's states added, saved and taken off again
    (fd draws one figure per model and the overlay: making the panels and their ticks was
    most of each figure's time). They are laid out by fixed margins (inches), not
    ``tight_layout``: every panel has the same labels."""
    n = len(edges)
    cols = n if n <= 4 else (3 if n % 3 == 0 and n <= 9 else 4)
    rows = math.ceil(n / cols)
    width, height = 4.2 * cols, 3.6 * rows + 0.6
    fig, axes = plt.subplots(rows, cols, figsize=(width, height), squeeze=False)
    fixed_margins(fig, rows, cols, 0.75, 0.2, 0.55, 0.95, 0.85, 0.85)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    highest = states.groupby("edge")["flow"].max()  # each panel's scale: its own edge's states, every model's
    by_panel = {key: group for key, group in states.groupby(["edge", "model"])}  # split once for every figure
    none = states.iloc[:0]
    for ax, edge in zip(axes.flat, edges):
        fd = fds[edge]
        k = np.linspace(0, fd.jam_density, 400)
        ax.plot(k, fd.flow(k), color="black", lw=1.8, label="FD (LWR)")
        ax.plot(k, fd.flow(k) + 0.05 * fd.capacity, color="grey", ls=":", lw=1.0, label="FD + 5 % of capacity")
        ax.set_title(f"{edge} ({fd.lanes} lane{'s' if fd.lanes > 1 else ''})", loc="left", fontsize=10, fontweight="bold")
        ax.set_xlabel("density (veh/km)")
        ax.set_ylabel("flow (veh/h)")
        ax.set_xlim(0, fd.jam_density * 1.1)
        ax.set_ylim(0, max(fd.capacity * 1.35, float(highest.get(edge, 0.0)) * 1.05))
        ax.grid(alpha=0.3)
    paths = []
    for models, title, stem, formats in figures:
        drawn = []
        for ax, edge in zip(axes.flat, edges):
            for i, model in enumerate(models):
                s = by_panel.get((edge, model), none)
                drawn.append(ax.scatter(s["density"], s["flow"], s=14, alpha=0.65, label=model, rasterized=True,
                                        **style(model, i)))
        handles, labels = axes[0][0].get_legend_handles_labels()
        drawn.append(fig.legend(handles, labels, loc="upper center", ncol=len(labels), frameon=False,
                                bbox_to_anchor=(0.5, 1 - 0.3 / height)))
        drawn.append(fig.suptitle(title, y=1 - 0.06 / height, va="top", fontsize=11))
        paths += save(fig, stem, formats, tight=False, close=False)
        for artist in drawn:
            artist.remove()
    plt.close(fig)
    return paths


def density_heatmap(agg: pd.DataFrame, order: list[str], models, ref: str, title: str, stem: Path):
    """Edge x time density, one row per model (reference first): the density on one shared
    colour scale, and beside it the difference to the reference (red: denser than it)."""
    models = [ref, *(m for m in models if m != ref)]
    begins = np.sort(agg["begin"].unique())
    matrices = {}
    for model in models:
        wide = agg[agg["model"] == model].pivot_table(index="edge", columns="begin", values="density")
        matrices[model] = wide.reindex(index=order, columns=begins).to_numpy()
    vmax = max(float(np.nanpercentile(m, 99.5)) for m in matrices.values()) or 1.0
    dmax = max((float(np.nanpercentile(np.abs(matrices[m] - matrices[ref]), 99.5)) for m in models[1:]),
               default=1.0) or 1.0
    n = len(order)
    step = max(1, math.ceil(n / 30))
    fontsize = 6 if n > 15 else 8
    rows, panel_h = len(models), min(5.0, 1.6 + 0.012 * n)
    # fixed margins (inches): the edge labels' width on the left, each column's colour bar on its right
    label_width = max((_text_width(str(e), fontsize) for e in order[::step]), default=0.05)
    left, bar = 0.45 + label_width + 0.12, 0.1 + 0.12 + 0.7
    bottom, top, gap_y = 0.5, 0.65, 0.35
    fig, axes = plt.subplots(rows, 2, figsize=(13, top + bottom + rows * panel_h + (rows - 1) * gap_y),
                             squeeze=False, sharex=True, sharey=True)
    fixed_margins(fig, rows, 2, left, bar, bottom, top, bar + 0.25, gap_y)
    span = (begins[0] / 60.0, (begins[-1] + (begins[1] - begins[0] if len(begins) > 1 else 60.0)) / 60.0)
    extent = (span[0], span[1], n - 0.5, -0.5)
    for row, model in enumerate(models):
        left_ax, right_ax = axes[row]
        im = left_ax.imshow(matrices[model], aspect="auto", interpolation="nearest", cmap="magma_r",
                            vmin=0, vmax=vmax, extent=extent)
        left_ax.set_title(model + (" (reference)" if model == ref else ""), loc="left", fontsize=10,
                          fontweight="bold")
        if model == ref:
            right_ax.set_visible(False)
            continue
        dm = right_ax.imshow(matrices[model] - matrices[ref], aspect="auto", interpolation="nearest", cmap="RdBu_r",
                             vmin=-dmax, vmax=dmax, extent=extent)
        right_ax.set_title(f"{model} - {ref}", loc="left", fontsize=10)
    for ax in axes[:, 0]:
        ax.set_yticks(range(0, n, step))
        ax.set_yticklabels(order[::step], fontsize=fontsize)
    for ax in axes[-1]:
        ax.set_xlabel("time (min)")
    axes[-1][1].xaxis.set_tick_params(labelbottom=True)
    _side_colorbar(fig, im, axes[:, 0], "density (veh/km)")
    if len(models) > 1:
        _side_colorbar(fig, dm, axes[1:, 1], f"difference to {ref} (veh/km)")
    labelled = f", one in {step} labelled" if step > 1 else ""
    fig.supylabel(f"{n} edges, by decreasing mean {ref} density{labelled}", fontsize=10, x=0.12 / 13)
    fig.suptitle(title, fontsize=_title_size(fig, title), y=1 - 0.08 / fig.get_size_inches()[1], va="top")
    return save(fig, stem, formats=("png",), tight=False)  # the fixed margins keep it all inside


def _side_colorbar(fig, image, column, label: str) -> None:
    """A colour bar 0.1 in right of a column of panels, over the middle 60 % of its height."""
    top, bottom = column[0].get_position(), column[-1].get_position()
    width = fig.get_size_inches()[0]
    height = top.y1 - bottom.y0
    cax = fig.add_axes((top.x1 + 0.1 / width, bottom.y0 + 0.2 * height, 0.12 / width, 0.6 * height))
    fig.colorbar(image, cax=cax, label=label)


def merge_search(trials, target: float, title: str, stem: Path):
    """The lane drop's merge search: each micro setting's discharge out of the bottleneck
    (``calibration.merge.MergeTrial``s, lowest over seeds), against lanes / tau_f and 90 %
    of it; a setting with a collision or an emergency braking is drawn red and not chosen."""
    fig, ax = plt.subplots(figsize=(9, 0.45 * len(trials) + 1.6))
    y = np.arange(len(trials))[::-1]
    ax.barh(y, [t.discharge for t in trials], color=["tab:blue" if t.safe else "tab:red" for t in trials])
    for yi, t in zip(y, trials):
        ax.text(t.discharge + target * 0.01, yi, f"{t.discharge:.0f}" + ("" if t.safe else
                f" ({t.collisions} collisions, {t.emergency_brakings} emergency brakings)"), va="center", fontsize=8)
    ax.axvline(target, color="black", lw=1, label=f"lanes / tau_f = {target:.0f} veh/h")
    ax.axvline(0.9 * target, color="grey", ls="--", lw=1, label="90 % of it")
    ax.set_yticks(y, [t.label for t in trials], fontsize=8)
    ax.set_xlim(0, target * 1.25)
    ax.set_xlabel("highest 5-minute discharge out of the bottleneck (veh/h)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(axis="x", alpha=0.3)
    return save(fig, stem, formats=("png",))


def calibration_fit(greens, measured, lift, green, yellow, title: str, stem: Path):
    """Left: micro stop-line crossings per green, the LIFT schedule fitted to them, and
    micro's saturated discharge line; the gap between the two lines is said on the figure
    (LIFT has no start-up: after its first vehicle it discharges at the saturation headway,
    where micro's next vehicles still accelerate from a stop).
    Right: start of each queued vehicle against its distance to the stop line, and the fit."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.4))
    for g in greens:
        c = np.sort(np.asarray(g.crossings)) - g.onset
        left.scatter(np.arange(1, len(c) + 1), c, s=12, color="black", alpha=0.35)
    n = max((len(g.crossings) for g in greens), default=1)
    k = np.arange(1, n + 1)
    left.plot(k, lift.reaction + (k - 1) * lift.tau_f, color="tab:blue",
              label=f"LIFT: {lift.reaction:.2f} s + (k-1) x {lift.tau_f:.3f} s")
    intercept = measured.saturation_intercept.mean
    left.plot(k, intercept + (k - 1) * lift.tau_f, color="grey", ls=":",
              label=f"micro saturated discharge: {intercept:.2f} s + (k-1) x {lift.tau_f:.3f} s")
    left.text(0.98, 0.03, f"LIFT runs {intercept - lift.reaction:.1f} s ahead of micro after the first vehicle:\n"
              "micro's next vehicles still accelerate from a stop (start-up\nlost time); LIFT's first crosses after "
              "the reaction time, then\none every tau_f (the paper's rule, which has no start-up)",
              transform=left.transAxes, ha="right", va="bottom", fontsize=8,
              bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
    if green is not None:
        left.axhline(green, color="tab:green", ls="--", lw=1, label=f"end of green ({green:g} s)")
        left.axhline(green + yellow, color="goldenrod", ls="--", lw=1, label=f"end of yellow ({green + yellow:g} s)")
    left.scatter([], [], s=12, color="black", alpha=0.35, label="micro crossings")
    left.set_xlabel("vehicle in the green (k)")
    left.set_ylabel("stop-line crossing after green onset (s)")
    left.legend(fontsize=8, loc="upper left")
    left.grid(alpha=0.3)
    d = np.array([s[0] for g in greens for s in g.starts])
    t = np.array([s[1] - g.onset for g in greens for s in g.starts])
    right.scatter(d, t, s=12, color="black", alpha=0.35, label="micro: vehicle starts moving")
    if len(d):
        w = measured.wave_speed_pooled
        a = float(np.mean(t - d / w))
        x = np.linspace(0, d.max(), 50)
        right.plot(x, a + x / w, color="tab:blue", label=f"fit: w = {w:.2f} m/s, tau_j = {lift.tau_j:.3f} s")
    right.set_xlabel("distance to the stop line at green onset (m)")
    right.set_ylabel("start after green onset (s)")
    right.legend(fontsize=8)
    right.grid(alpha=0.3)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return save(fig, stem, formats=("png",))


def bench_scaling(rows: list[dict], exponents: dict[str, float], title: str, stem: Path) -> list[Path]:
    """Wall time against vehicle-link events, log-log, one line per model, its cost exponent
    (``bench.exponents``) in the legend (1: linear in the work)."""
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    models = list(dict.fromkeys(r["model"] for r in rows))
    for i, model in enumerate(models):
        mine = sorted((r["vehicle_link_events"], r["wall_s"], r["size"]) for r in rows if r["model"] == model)
        events, walls = [m[0] for m in mine], [m[1] for m in mine]
        slope = exponents.get(model, float("nan"))
        label = f"{model} (exponent {slope:.2f})" if slope == slope else model
        ax.plot(events, walls, marker="o", label=label, **style(model, i))
        if i == 0:
            for e, w, size in mine:
                if size:
                    ax.annotate(f"{size}x{size}", (e, w), textcoords="offset points", xytext=(4, -12), fontsize=8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("vehicle-link events")
    ax.set_ylabel("wall time (s)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, stem)
