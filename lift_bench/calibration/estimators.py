"""Estimators of discharge and start-up wave from stop-line crossings and start times.

Pure functions on plain numbers, so they can be checked against synthetic data with a
known answer. A *green* here is one saturated discharge: its onset time, the crossing
times of the vehicles it served, those of the vehicles that stood in the queue at its onset
(the saturated part), and the (distance to stop line, start time) of those vehicles.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Green:
    onset: float
    green: float  # length of the green (s); crossings after it used the yellow
    crossings: list[float] = field(default_factory=list)  # every crossing until the next onset
    queued: list[float] = field(default_factory=list)  # crossings of vehicles queued at the onset
    starts: list[tuple[float, float]] = field(default_factory=list)  # (distance m, start time s)


@dataclass(frozen=True)
class Estimate:
    mean: float
    std: float
    n: int

    def as_dict(self, digits: int = 3) -> dict:
        return {"mean": round(self.mean, digits), "std": round(self.std, digits), "n": self.n}


def _estimate(values) -> Estimate:
    v = np.asarray(list(values), dtype=float)
    if len(v) == 0:
        return Estimate(float("nan"), float("nan"), 0)
    return Estimate(float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0, len(v))


def saturation_headway(greens: list[Green], skip: int = 4) -> Estimate:
    """Headways between consecutive crossings of queued vehicles after the first ``skip``."""
    gaps = []
    for g in greens:
        c = np.sort(np.asarray(g.queued, dtype=float))
        gaps += list(np.diff(c[skip:]))
    return _estimate(gaps)


def startup_headways(greens: list[Green], saturation: float, positions: int = 8,
                     margin: float = 0.02) -> list[float]:
    """Mean headways of the 2nd, 3rd, ... queued vehicle of a green (over the greens that
    discharge that many), as long as each is more than ``margin`` (relative) above the
    ``saturation`` headway: micro's start-up, vehicle by vehicle, that LIFT's
    ``startup_headways`` replays before its steady headway."""
    out = []
    for k in range(1, positions):
        h = [float(np.diff(np.sort(np.asarray(g.queued, dtype=float))[k - 1:k + 1])[0]) for g in greens
             if len(g.queued) > k]
        if not h or float(np.mean(h)) <= saturation * (1.0 + margin):
            break
        out.append(round(float(np.mean(h)), 2))
    return out


def vehicles_per_green(greens: list[Green]) -> Estimate:
    return _estimate(len(g.crossings) for g in greens)


def startup_lost_time(greens: list[Green]) -> Estimate:
    """First crossing minus green onset."""
    return _estimate(min(g.crossings) - g.onset for g in greens if g.crossings)


def yellow_use(greens: list[Green]) -> tuple[Estimate, float]:
    """Crossings per green after the green ended (in the yellow), and the latest of them
    in seconds after the green's end (0 if none)."""
    late = [[c - g.onset - g.green for c in g.crossings if c >= g.onset + g.green] for g in greens]
    latest = max((max(x) for x in late if x), default=0.0)
    return _estimate(len(x) for x in late), float(latest)


def wave_fit(starts: list[tuple[float, float]]) -> tuple[float, float]:
    """Least-squares start = a + distance / w; returns (w in m/s, a in s)."""
    d = np.asarray([s[0] for s in starts], dtype=float)
    t = np.asarray([s[1] for s in starts], dtype=float)
    slope, intercept = np.polyfit(d, t, 1)
    return float(1.0 / slope), float(intercept)


def wave_speed(greens: list[Green], min_vehicles: int = 5) -> tuple[Estimate, float, float]:
    """Backward (start-up) wave speed: spread over greens, and the pooled fit (w, a).

    Start times are relative to each green's onset; greens with fewer than
    ``min_vehicles`` standing vehicles are skipped.
    """
    per_green, pooled = [], []
    for g in greens:
        rel = [(d, t - g.onset) for d, t in g.starts]
        if len(rel) >= min_vehicles:
            per_green.append(wave_fit(rel)[0])
            pooled += rel
    if not pooled:
        return _estimate([]), float("nan"), float("nan")
    w, a = wave_fit(pooled)
    return _estimate(per_green), w, a


def saturation_intercept(greens: list[Green], headway: float, skip: int = 4) -> Estimate:
    """Where the saturated discharge line starts: c_k - onset - (k - 1) * headway for the
    vehicles after the first ``skip`` of each green (1-based k). This is the signal
    engineer's start-up lost time: a model that discharges at ``headway`` from its first
    vehicle on must start this late to serve the same vehicles at the same times."""
    values = []
    for g in greens:
        c = np.sort(np.asarray(g.queued, dtype=float))
        k = np.arange(len(c))
        values += list((c - g.onset - k * headway)[skip:])
    return _estimate(values)


def served_per_green(green: float, reaction: float, headway: float) -> int:
    """Vehicles a LIFT green of ``green`` seconds serves from a standing queue."""
    if green <= reaction:
        return 0
    return int(np.floor((green - reaction) / headway - 1e-9)) + 1


def standing_queue(greens: list[Green]) -> tuple[Estimate, Estimate]:
    """(stop offset, jam spacing) of the queues standing at the onsets: the distance of the
    first vehicle's front to the stop line, and the spacing of consecutive fronts (m)."""
    offsets, spacings = [], []
    for g in greens:
        d = np.sort(np.asarray([s[0] for s in g.starts], dtype=float))
        if len(d):
            offsets.append(d[0])
            spacings += list(np.diff(d))
    return _estimate(offsets), _estimate(spacings)


def behind_turner_excess(greens, saturation: float, every: int, skip: int = 6,
                         gap: float = 4.0) -> dict[int, float]:
    """From mixed discharges (per green, its crossings in order as (time, whether a
    turner)), every ``every``-th vehicle scheduled to turn: for a straight vehicle k
    vehicles behind the last turner (1: right behind it), its mean headway over
    ``saturation`` (a pure straight stream's). Only inside a discharge: from the
    ``skip``-th vehicle of a green on (past the start-up), each headway under ``gap`` s, and
    k below ``every``: a straight vehicle ``every`` or more behind one crossed out of the
    order the test scheduled (on an OpenStreetMap cut, micro's test once had one 5 behind
    at 1.24 s over the pure stream, which alone took the fitted share to its 0.95 bound)."""
    by_k: dict[int, list[float]] = {}
    for _onset, crossings in greens:
        last = None  # index of the last turner
        for i, (t, turner) in enumerate(crossings):
            if turner:
                last = i
                continue
            if i < skip or last is None or i - last >= every or t - crossings[i - 1][0] >= gap:
                continue
            by_k.setdefault(i - last, []).append(t - crossings[i - 1][0] - saturation)
    return {k: float(np.mean(v)) for k, v in sorted(by_k.items())}


def recovery_share(excess: dict[int, float], steps: int = 96) -> float:
    """The share phi of its leader's excess headway a straight vehicle keeps, fitted (least
    squares over the later k, each weighted alike) to excess_k = phi^(k - k0) excess_k0,
    k0 the nearest follower measured: 1, right behind the turner, unless no headway behind
    it was inside a discharge (a slow turner at a priority junction keeps the next one more
    than ``behind_turner_excess``'s gap behind: Bologna's Acosta, 0.39 / 0.21 / 0.10 s at
    k = 2 / 3 / 4 and none at 1). 0 where that follower is not slowed (excess_k0 <= 0)."""
    if not excess:
        return 0.0
    k0 = min(excess)
    first = excess[k0]
    later = [(k, e) for k, e in excess.items() if k > k0]
    if first <= 0.0 or not later:
        return 0.0
    shares = np.linspace(0.0, 0.95, steps)
    errors = [sum((first * phi ** (k - k0) - e) ** 2 for k, e in later) for phi in shares]
    return float(shares[int(np.argmin(errors))])
