"""Gap-acceptance fits: Harders' formula, LIFT's two gap rules replayed on a measured major
stream (the lag rule and the Harders gate), and each fitted to micro's minor crossings
(``movements`` measures them on test junctions; this module only fits)."""

from __future__ import annotations

import math

import numpy as np


def harders(flow, critical_gap: float, follow_up: float):
    """Harders' capacity (veh/h) against major flows (veh/h)."""
    q = np.asarray(flow, dtype=float) / 3600.0
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(q > 0, q * np.exp(-q * critical_gap) / -np.expm1(-q * follow_up), 1.0 / follow_up)
    return c * 3600.0


def fit_gaps(flows, capacities) -> tuple[float, float]:
    """(critical gap, follow-up) of the Harders curve nearest the measured capacities (least
    squares of relative errors, ``_relative``). The follow-up is what a free road leaves:
    3600 / the capacity at zero major flow, where one was measured; then the critical gap
    alone is fitted."""
    from scipy.optimize import least_squares

    q, c = np.asarray(flows, float), np.asarray(capacities, float)
    scale = _relative(c, FORMULA_FLOOR)
    if (q == 0).any() and c[q == 0].mean() > 0:
        follow = 3600.0 / float(c[q == 0].mean())
        fit = least_squares(lambda p: (harders(q, p[0], follow) - c) / scale, x0=[6.0], bounds=([0.5], [30.0]))
        return float(fit.x[0]), follow
    fit = least_squares(lambda p: (harders(q, *p) - c) / scale, x0=[6.0, 2.5], bounds=([0.5, 0.5], [30.0, 10.0]))
    return float(fit.x[0]), float(fit.x[1])


# The least scale of a capacity's error, as a share of the largest (the zero-flow one). A
# formula of a random major flow (Harders') cannot follow the near-blocked end, where the
# test's major stream is a saturated platoon: there a tenth keeps that end from bending the
# fit across the range. The lag rule keeps that tenth too, each run fitted on its own:
# fitted to each flow's mean instead (at a tenth or at 3 %), the netgenerate grid's
# permissive left took a critical gap of 6.01 s instead of 6.13 s, and lift's VHT there went
# from -4.4 to -6.1 % of micro's (a network's permissive turners face platoons the test's
# steady stream has not). The gate with a least lag is there for the saturated end, so it is
# fitted to nearly every flow's relative error: 3 % (43 veh/h of a 1 440 veh/h free
# capacity, some 20 vehicles in a test's half hour) keeps a flow where micro passes a
# handful of vehicles, whose count is mostly chance, from ruling the fit.
FORMULA_FLOOR = 0.1
GATE_FLOOR = 0.03


def _relative(capacities, floor: float) -> np.ndarray:
    """The scale of each capacity's error in a fit: the capacity itself, but at least
    ``floor`` of the largest, so that the fit is one of relative errors across the range."""
    c = np.asarray(capacities, dtype=float)
    return np.maximum(c, max(floor * float(c.max()), 1.0))


def _means(counts, seeds: int) -> np.ndarray:
    """Per flow, the mean over its ``seeds`` runs (runs in order of flow, ``seeds`` each):
    what the movement table reports and a model is compared with."""
    counts = np.asarray(counts, dtype=float)
    return counts.reshape(-1, seeds, *counts.shape[1:]).mean(axis=1)


def lag_rule_counts(majors, start: float, end: float, critical_gaps, follow_up: float) -> np.ndarray:
    """Crossings in [start, end) of a saturated minor stream under LIFT's lag rule (it goes
    a critical gap after the last major crossing, its followers a follow-up apart, until
    the next major crossing) against the major crossing times ``majors``, for each of
    ``critical_gaps``."""
    m = np.concatenate(([-1e9], np.sort(np.asarray(majors, dtype=float)), [1e9]))
    t_c = np.asarray(critical_gaps, dtype=float)[None, :]
    first = m[:-1, None] + t_c
    first = np.where(first < start, first + np.ceil((start - first) / follow_up) * follow_up, first)
    upper = np.minimum(m[1:], end)[:, None]
    return np.maximum(0.0, np.ceil((upper - first) / follow_up - 1e-9)).sum(axis=0)


def _averaged_flow(majors, times: np.ndarray, window: float, step: float) -> np.ndarray:
    """The major flow (veh/s) averaged exponentially over ``window`` at ``times``, the ends
    of steps of ``step`` from 0: the flow LIFT's ``harders`` rule sees."""
    from scipy.signal import lfilter

    bins = np.concatenate(([0.0], times))
    arrivals = np.histogram(np.asarray(majors, dtype=float), bins=bins)[0].astype(float)
    return lfilter([1.0 / window], [1.0, -math.exp(-step / window)], arrivals)


def gate_rule_counts(majors, start: float, end: float, critical_gaps, follow_up: float, window: float,
                     lanes: int = 1, step: float = 0.5) -> np.ndarray:
    """Crossings in [start, end) of a saturated minor stream under LIFT's ``harders`` rule
    (its headway that of Harders' capacity against the major flow averaged exponentially
    over ``window``) against the major crossing times ``majors``, for each of
    ``critical_gaps``: the integral of the capacity over the window, on a ``step`` grid (a
    stream whose headway follows a slowly varying average)."""
    times = np.arange(0.0, end + step / 2, step)[1:]
    measured = _averaged_flow(majors, times, window, step)[times > start]
    t_c = np.asarray(critical_gaps, dtype=float)
    return lanes * harders(measured[:, None] * 3600.0, t_c[None, :], follow_up).sum(axis=0) / 3600.0 * step


def gate_lag_counts(majors, start: float, end: float, critical_gaps, min_lags, follow_up: float, window: float,
                    lanes: int = 1, step: float = 0.2) -> np.ndarray:
    """Crossings in [start, end) of a saturated minor stream under LIFT's ``harders`` rule
    with a least lag (a vehicle crosses once the headway of Harders' capacity against the
    averaged major flow has passed since the last minor crossing and ``min_lag`` since the
    last major one) against the major crossing times ``majors``: one count per (critical
    gap, min lag). Replayed as events on a ``step`` grid: a crossing found at a grid time
    is timed where its later constraint ended, so the grid does not round headways up."""
    times = np.arange(step, end + step / 2, step)
    flows = _averaged_flow(majors, times, window, step) * 3600.0  # veh/h at each time
    m = np.sort(np.asarray(majors, dtype=float))
    before = np.searchsorted(m, times, side="right") - 1
    last_major = m[np.maximum(before, 0)] if len(m) else np.zeros_like(times)
    last_major = np.where(before >= 0, last_major, -math.inf)
    counted = times >= start
    times, last_major = times[counted], last_major[counted]
    # each time's headway (rows) for each critical gap (columns)
    headways = 3600.0 / (lanes * harders(flows[counted, None], np.asarray(critical_gaps, dtype=float)[None, :],
                                         follow_up))
    lags = np.asarray(min_lags, dtype=float)[None, :]
    previous = np.full((headways.shape[1], lags.shape[1]), -math.inf)
    count = np.zeros_like(previous)
    for s, headway, major in zip(times, headways[:, :, None], last_major):
        at = np.maximum(previous + headway, major + lags)
        go = at <= s + 1e-9
        previous = np.where(go, np.maximum(at, s - step), previous)
        count += go
    return count


def fit_gate_lag(runs, start: float, end: float, window: float, critical_gap: float, follow_up: float,
                 lanes: int = 1, seeds: int = 1) -> tuple[float, float]:
    """(critical gap, min lag) with which the ``harders`` rule with a least lag
    (``gate_lag_counts``), replayed on the major crossings micro's minor stream saw, crosses
    as many minor vehicles as micro did (least squares of the relative errors of each flow's
    mean over its ``seeds`` runs), the follow-up kept, around the critical gap fitted without
    a lag (``fit_gate_rule``, 4 s below to 1 s above it) and lags 0 to 8 s, then both
    finer (0.05 s and 0.25 s)."""
    observed = _means([count for _, count in runs], seeds)
    scale = _relative(observed, GATE_FLOOR)[:, None, None]

    def best(gaps, lags) -> tuple[float, float]:
        counts = _means(np.stack([gate_lag_counts(majors, start, end, gaps, lags, follow_up, window, lanes)
                                  for majors, _ in runs]), seeds)
        error = (((counts - observed[:, None, None]) / scale) ** 2).sum(axis=0)
        i, j = np.unravel_index(int(np.argmin(error)), error.shape)
        return float(gaps[i]), float(lags[j])

    gap, lag = best(np.arange(max(0.5, critical_gap - 4.0), critical_gap + 1.001, 0.25), np.arange(0.0, 8.01, 0.5))
    gap, lag = best(np.arange(max(0.5, gap - 0.3), gap + 0.301, 0.05), np.arange(max(0.0, lag - 0.5), lag + 0.51, 0.25))
    return round(gap, 2), round(lag, 2)


def fit_gate_rule(runs, start: float, end: float, window: float, lanes: int = 1) -> tuple[float, float]:
    """(critical gap, follow-up) with which LIFT's ``harders`` rule, replayed on the major
    crossings micro's minor stream saw (``gate_rule_counts``), crosses as many minor vehicles
    as micro did, fitted as ``fit_lag_rule`` is. Fitted on micro's own streams, the fit sees
    what the average of a real stream costs or gives (Harders' formula is convex in the flow)."""
    return _fit_rule(lambda majors, critical, t_f: gate_rule_counts(majors, start, end, critical, t_f, window, lanes),
                     runs, start, end, lanes)


def fit_capacity_curve(runs, start: float, end: float, window: float, lanes: int = 1, seeds: int = 1,
                       step: float = 0.5) -> tuple[tuple[float, float], ...]:
    """lwr's capacity curve of a yielding movement: (major flow, capacity per lane) pairs in
    veh/h, one at each flow's mean of the major flow averaged over ``window`` (the flow lwr's
    movement sees), piecewise linear between them and held beyond the ends, never rising
    with the major flow; the one with which lwr's rule (the curve at the averaged flow,
    integrated over time), replayed on the major crossings micro's minor stream saw,
    crosses as many minor vehicles as micro did (least squares of each flow's mean's
    relative error, ``_relative`` without a floor). The replayed count is linear in the
    capacities, so the fit is a non-negative least squares on their decrements: exact, no
    search. Why a measured curve and not a formula: each formula of a major flow we tried
    (Harders', Tanner's with the major stream's least headway, Cowan's M3 with bunching),
    fitted on the same replays, misses micro's curve on the test city's right minor link by
    more than 50 % at 1 500 or 1 800 veh/h, where the test's major stream becomes a
    saturated platoon."""
    from scipy.optimize import nnls

    times = np.arange(step, end + step / 2, step)
    counted = times > start
    averaged = [_averaged_flow(majors, times, window, step)[counted] * 3600.0 for majors, _ in runs]
    knots = np.unique(np.round(_means([f.mean() for f in averaged], seeds), 1))
    if len(knots) < 2:
        return ()
    hats = np.eye(len(knots))
    weights = _means(np.stack([[lanes * np.interp(f, knots, hat).sum() * step / 3600.0 for hat in hats]
                               for f in averaged]), seeds)  # count per (veh/h per lane) of each knot
    observed = _means([count for _, count in runs], seeds)
    scale = _relative(observed, 0.0)
    falls = np.triu(np.ones((len(knots), len(knots))))  # capacities = falls @ decrements, decrements >= 0
    decrements, _ = nnls(weights @ falls / scale[:, None], observed / scale)
    capacities = falls @ decrements
    return tuple((float(q), round(float(c), 1)) for q, c in zip(knots, capacities))


def misfit(counts, runs, seeds: int, floor: float = GATE_FLOOR) -> float:
    """How far a rule's replayed counts are from micro's over ``runs`` (in order of major
    flow, ``seeds`` runs each): the largest error of the mean count of a flow, relative to
    ``_relative``'s scale (at least ``floor`` of the largest count)."""
    model, observed = _means(counts, seeds), _means([count for _, count in runs], seeds)
    return float(np.max(np.abs(model - observed) / _relative(observed, floor)))


def fit_lag_rule(runs, start: float, end: float, lanes: int = 1) -> tuple[float, float]:
    """(critical gap, follow-up per lane) with which LIFT's lag rule, replayed on the major
    crossings micro's minor stream saw, crosses as many minor vehicles as micro did (least
    squares of relative errors over ``runs``, each (major crossing times, minor crossings),
    at least ``FORMULA_FLOOR``): LIFT's major
    streams are spaced by the road as micro's are, so fitting its own rule to them, not a
    Poisson formula, is what makes its capacity micro's."""
    return _fit_rule(lambda majors, critical, t_f: lag_rule_counts(majors, start, end, critical, t_f / lanes),
                     runs, start, end, lanes)


def _fit_rule(counts, runs, start: float, end: float, lanes: int) -> tuple[float, float]:
    """The (critical gap, follow-up) whose replayed counts (``counts(majors, critical gaps,
    follow-up)``: one per critical gap) are nearest micro's over ``runs``. The follow-up is
    the free road's (the window over the crossings of the runs without a major vehicle),
    where there are such runs; then the critical gap alone is fitted. A coarse grid, then a
    fine one around its best."""
    observed = np.asarray([count for _, count in runs], dtype=float)
    scale = _relative(observed, FORMULA_FLOOR)[:, None]

    def best(critical, follow) -> tuple[float, float]:
        score, at = math.inf, (math.nan, math.nan)
        for t_f in follow:
            model = np.stack([counts(majors, critical, t_f) for majors, _ in runs])
            error = (((model - observed[:, None]) / scale) ** 2).sum(axis=0)
            k = int(np.argmin(error))
            if error[k] < score:
                score, at = float(error[k]), (float(critical[k]), float(t_f))
        return at

    def around(value: float) -> np.ndarray:
        return np.arange(max(0.5, value - 0.1), value + 0.1001, 0.01)

    free = [count for majors, count in runs if len(majors) == 0 and count > 0]
    if free:
        t_f = lanes * (end - start) / float(np.mean(free))
        t_c, _ = best(np.arange(1.0, 15.0001, 0.1), [t_f])
        return best(around(t_c), [t_f])
    t_c, t_f = best(np.arange(1.0, 15.0001, 0.1), np.arange(1.0, 5.0001, 0.1))
    return best(around(t_c), around(t_f))
