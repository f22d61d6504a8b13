"""The calibration's movement table at a glance (``liftbench calibrate`` on a network): each
type's saturation headway and free-flow delay in micro beside LIFT's rules, and each
yielding type's capacity against the major flow, micro's beside Harders' formula fitted to
it and lift's and lwr's on the same test junction, and the mixed stream's slowness behind a
turner, micro's beside LIFT's ``recovery``.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..models.lift.priority import gap_kind
from ..plots import save, style


def movement_table(table, lift, effective_length: float, title: str, stem: Path) -> list[Path]:
    """The movement table (``calibration.movements``) at a glance. Top left: each type's
    saturation headway in micro beside its FD's l_eff / v + tau_j at its internal lane's speed
    and LIFT's exit headway (max of that and tau_f). Top right: the time a lone vehicle loses
    through the junction in micro beside LIFT's braking-and-accelerating rule (and, where it
    yields, the approach delay the preset's gaps give). Then, per
    yielding type, its capacity against the major flow: micro's points, the Harders curve
    fitted to them, lift's and lwr's (with its capacity curve) on the same test junction.
    Last, where the network has one, the mixed stream (``_mixed_panel``)."""
    rows = table.rows
    yielding = [r for r in rows if r.capacities]
    cols = 3
    n_rows = 1 + math.ceil((len(yielding) + (table.mixed is not None)) / cols)
    fig = plt.figure(figsize=(4.6 * cols, 3.8 * n_rows))
    grid = fig.add_gridspec(n_rows, cols)
    labels = [f"{r.type.direction}\n{r.type.control}" for r in rows]
    x = np.arange(len(rows))
    ax = fig.add_subplot(grid[0, :2])
    width = 0.27
    sat = [r.saturation_headway for r in rows]
    ax.bar(x - width, sat, width, color="black", alpha=0.7, label="micro: saturation headway")
    ax.bar(x, [r.fd_headway for r in rows], width, color="tab:gray", label="movement FD: l_eff / v_internal + tau_j")
    ax.bar(x + width, [max(lift.tau_f, r.fd_headway) for r in rows], width, color="tab:blue",
           label=f"LIFT: max(tau_f = {lift.tau_f:g} s, movement FD)")
    for k, r in enumerate(rows):
        if r.saturation_headway != r.saturation_headway:
            ax.text(k - width, 0.05, "yields", rotation=90, fontsize=7, ha="center", va="bottom")
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylabel("exit headway per lane (s)")
    tallest = max([h for r in rows for h in (r.saturation_headway, r.fd_headway, lift.tau_f) if h == h])
    ax.set_ylim(0.0, 1.3 * tallest)  # room above the bars for the legend: a turnaround's bar is the tallest
    ax.legend(fontsize=7, loc="upper center", ncol=3)
    ax.grid(axis="y", alpha=0.3)
    ax.set_title(f"saturation headways (l_eff = {effective_length:g} m)", fontsize=9)
    ax = fig.add_subplot(grid[0, 2])
    ax.bar(x - 0.2, [r.free_delay for r in rows], 0.4, color="black", alpha=0.7, label="micro: a lone vehicle")
    gaps = lift.gaps.table()
    lift_delay = [r.kinematic_delay + (gaps[gap_kind(r.type.direction, r.type.control == "permissive")][2]
                                       if r.type.yields else 0.0) for r in rows]
    ax.bar(x + 0.2, lift_delay, 0.4, color="tab:blue", label="LIFT: braking + accelerating\n(+ approach delay if it yields)")
    ax.set_xticks(x, labels, fontsize=6, rotation=60)
    ax.set_ylabel("time lost through the junction (s)")
    ax.legend(fontsize=7)
    ax.grid(axis="y", alpha=0.3)
    ax.set_title("free-flow delay", fontsize=9)
    for k, r in enumerate(yielding):
        ax = fig.add_subplot(grid[1 + k // cols, k % cols])
        q = np.array(list(r.capacities))
        fine = np.linspace(0.0, q.max(), 100)
        ax.plot(q, list(r.capacities.values()), "o", color="black", label="micro")
        ax.plot(fine, r.fitted(fine), color="tab:gray", ls="--",
                label=f"Harders' formula: t_c {r.critical_gap:.1f} s, t_f {r.follow_up:.1f} s")
        for i, (model, values) in enumerate(r.models.items()):
            if model == "lift":
                label = f"lift: {r.lift_rule_text(units=True)}"
            else:
                label = f"{model}: micro's capacity curve" if model == "lwr" and r.lwr_curve else model
            ax.plot(list(values), list(values.values()), marker=".", label=label, **style(model, i))
        ax.set_xlabel("major flow (veh/h)")
        ax.set_ylabel("minor capacity (veh/h)")
        ax.set_title(f"{r.type.direction} {r.type.control} ({r.type.lanes} lane, {r.type.speed:g} m/s)", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_ylim(bottom=0)
    if table.mixed is not None:
        _mixed_panel(fig.add_subplot(grid[1 + len(yielding) // cols, len(yielding) % cols]), table, lift)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return save(fig, stem, formats=("png",))


def _mixed_panel(ax, table, lift) -> None:
    """The mixed stream: micro's straight vehicles' excess headway by how far behind the last
    turner they are, beside LIFT's on the same stream (the turner's movement headway over
    the straight one's, then ``recovery`` times the one before)."""
    straight, turn = (table.row(t) for t in table.mixed)
    k = np.array(list(table.behind_turner))
    first = max(lift.tau_f, turn.fd_headway) - max(lift.tau_f, straight.fd_headway)
    ax.bar(k - 0.2, list(table.behind_turner.values()), 0.4, color="black", alpha=0.7, label="micro")
    ax.bar(k + 0.2, first * lift.recovery ** (k - 1), 0.4, color="tab:blue",
           label=f"LIFT: recovery {lift.recovery:g}")
    ax.set_xticks(k)
    ax.set_xlabel(f"straight vehicles behind the last {turn.type.direction} turner")
    ax.set_ylabel("headway over a straight stream's (s)")
    ax.set_title(f"mixed stream, one lane, every {table.mixed_every}th turning", fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7)
