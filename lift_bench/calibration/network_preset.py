"""A network's calibrated preset from its movement table (``movements``): LIFT's tau_f,
tau_j, reaction, start-up, stop offset, gaps and ``recovery``, lwr's gaps and capacity
curves, MESO's net gaps, each with the reason in words (``liftbench calibrate`` on a
network). Pure: it reads the table, runs nothing."""

from __future__ import annotations

import dataclasses
import math

from ..models.lift.kinematics import unstoppable_time
from ..models.lift.priority import gap_kind
from ..presets import Gap, Gaps, ModelParams
from .junctions import Vehicle
from .movements import Table


def gaps_of(table: Table, base: Gaps, model: str) -> Gaps:
    """The gaps fitted for each kind of yielding movement (a permissive green, a minor link
    of each direction) on its most common type, with the approach delay measured there;
    else ``base``'s. A permissive green's turns and straights share one kind, whose test
    is the left's against the opposite straight stream: its left type fits it whenever
    there is one, however many rights (Wildau's 10 permissive rights, against 9 lefts, gave
    every left a right's gaps, which yield to nothing in that test, and its lefts barely
    yielded). ``model``: ``lift`` (the rule chosen for the type, fitted on micro's own
    major streams, with its capacity curve if it is the curve gate) or ``lwr`` (Harders'
    formula, fitted against the nominal major flows, and the capacity curve it runs with,
    fitted on micro's major streams)."""
    fitted = {}
    for row in sorted((r for r in table.rows if r.capacities), key=_kind_order):  # the one that fits its kind last
        kind = gap_kind(row.type.direction, row.type.control == "permissive")
        measured = Gap(critical_gap=round(row.critical_gap, 2), follow_up=round(row.follow_up, 2),
                       approach_delay=round(row.approach_delay, 2), rule="harders",
                       curve=[list(p) for p in row.lwr_curve])
        fitted[kind] = row.lift_gap(measured) if model == "lift" else measured
    return dataclasses.replace(base, **fitted)


def _kind_order(row) -> tuple:
    """Rows in the order in which their fits replace each other for their kind: a
    permissive green's left after its rights and straights, the most common type last."""
    t = row.type
    return (t.control != "permissive" or t.direction in ("left", "uturn"), t.count)


def derive_network(table: Table, base: ModelParams, vehicle: Vehicle) -> tuple[ModelParams, dict]:
    """LIFT from the table: tau_f the smallest saturation headway measured (the fastest
    movement's; with ``movement_speeds`` a slower movement keeps its own FD's, l_eff / v +
    tau_j), tau_j l_eff / w of the most common straight type's start-up wave, the reaction
    its first vehicle's lost time, the stop offset where it stood; the rules that read the
    network on (movement speeds, speed changes, yielding) and the fitted gaps. MESO (one
    headway for every edge, to which SUMO adds l_eff / v itself): tauff = taufj = taujf the
    net gap of the reference's saturation headway at its speed, taujj = tau_j. Micro is
    unchanged. Also the reasons, in words."""
    ref = table.reference
    reasons = {}
    gaps = gaps_of(table, base.lift.gaps, "lift")
    lwr = dataclasses.replace(base.lwr, gaps=gaps_of(table, base.lwr.gaps or base.lift.gaps, "lwr"))
    base = dataclasses.replace(base, lwr=lwr)
    if ref is None:
        lift = dataclasses.replace(base.lift, gaps=gaps)
        reasons["lift"] = "the network has no straight movement that does not yield to measure a saturation " \
                          "headway on: tau_f, tau_j and the reaction stay the base preset's"
        return dataclasses.replace(base, lift=lift), reasons
    fastest = min((r for r in table.rows if r.saturation is not None), key=lambda r: r.saturation_headway)
    s = ref.saturation
    tau_f = fastest.saturation_headway
    tau_j = vehicle.effective_length / s.wave_speed_pooled
    lift = dataclasses.replace(base.lift, tau_f=round(tau_f, 3), tau_j=round(tau_j, 3),
                               reaction=round(max(0.0, s.first_lost_time.mean), 3),
                               stop_offset=round(max(0.0, s.stop_offset.mean), 3), movement_speeds=True,
                               speed_changes=True, yielding=True, gaps=gaps,
                               startup_headways=list(ref.startup_headways), yellow_is_green=False, yellow_used=0.0,
                               yellow_kinematic=True, queue_starts=True, rear_on_edge=True,
                               recovery=(round(table.recovery, 2) if not math.isnan(table.recovery)
                                         else base.lift.recovery),
                               **lane_queues(base.micro.lane_change))
    reasons["lift"] = (f"tau_f = {tau_f:.3f} s, the saturation headway of {fastest.type.direction} "
                       f"{fastest.type.control} movements ({fastest.type.internal_speed:g} m/s), the smallest; "
                       f"tau_j, reaction, start-up headways and stop offset from {ref.type.direction} "
                       f"{ref.type.control} at {ref.type.speed:g} m/s ({ref.type.count} movements, the most common "
                       f"straight type); a yellow counts as green while a vehicle can no longer stop before the line "
                       f"(yellow_kinematic: {unstoppable_time(ref.type.speed, ref.type.internal_speed, vehicle.decel):.2f} s "
                       f"on that type; micro's vehicles took {s.yellow_crossings.mean:.2f} per {table.yellow:g} s yellow "
                       f"at the end of a saturated test green, {s.yellow_crossings.mean * ref.saturation_headway:.2f} s "
                       f"of it at the saturation headway, deciding at their action steps); gaps fitted to LIFT's rules on micro's major streams "
                       f"(per kind the lag rule, the Harders gate with its least lag, or the curve gate with micro's capacity "
                       f"curve, without or with that lag, whichever LIFT's own test runs put nearer micro's), lwr's to "
                       f"Harders' formula, and micro's capacity curve, fitted on the same streams, which lwr runs with"
                       + _recovery_reason(table)
                       + _lane_reason(lift))
    speed = ref.type.speed
    net_gap = round(max(ref.saturation_headway - vehicle.effective_length / speed, 0.01), 3)
    meso = dataclasses.replace(base.meso, tauff=net_gap, taufj=net_gap, taujf=net_gap, taujj=round(tau_j, 3))
    reasons["meso"] = (f"tauff = taufj = taujf = the net gap of the saturation headway {ref.saturation_headway:.3f} s "
                       f"at {speed:g} m/s; taujj = tau_j")
    return dataclasses.replace(base, lift=lift, meso=meso), reasons


def lane_queues(lane_change: dict) -> dict:
    """LIFT's lane queues from micro's lane-change parameters: on, with SUMO's LC2013
    look-ahead, 10 s x lcStrategic (1) and lcLookaheadLeft (2) times that leftwards; with
    strategic changes off (lcStrategic < 0) a vehicle moves to its lanes only where it must,
    so the look-ahead is 0 (two vehicle lengths)."""
    strategic = float(lane_change.get("lcStrategic", 1.0))
    return {"lane_queues": True, "lane_lookahead": round(10.0 * max(strategic, 0.0), 3),
            "lookahead_left": float(lane_change.get("lcLookaheadLeft", 2.0))}


def _lane_reason(lift) -> str:
    return (f"; lane_queues on: a turn's queue has its own lanes' share of the link's storage, as micro's stands "
            f"in them, with micro's strategic look-ahead, {lift.lane_lookahead:g} s (x {lift.lookahead_left:g} "
            f"leftwards; SUMO's LC2013: 10 s x lcStrategic, x lcLookaheadLeft)")


def _recovery_reason(table: Table) -> str:
    if table.mixed is None:
        return "; recovery stays the base preset's (no straight and turning type to mix)"
    if math.isnan(table.recovery):
        return ("; recovery stays the base preset's (the mixed stream's straight vehicles behind a turner were "
                "measured at fewer than two positions inside a discharge)")
    straight, turn = table.mixed
    excess = ", ".join(f"{k} behind {e:.2f} s" for k, e in table.behind_turner.items())
    return (f"; recovery = {table.recovery:.2f}, the share of a turner's excess headway a straight follower keeps "
            f"(micro's straight vehicles behind a {turn.direction} turner on one lane: {excess} over "
            f"their pure stream's {table.row(straight).saturation_headway:.2f} s)")
