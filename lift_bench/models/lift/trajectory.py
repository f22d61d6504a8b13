"""Where a LIFT vehicle is on its link between arrival and stop-line crossing.

LIFT has no positions, so the edge measures need a trajectory consistent with the model:
the vehicle drives at free speed from the upstream end until it reaches the queue, then
stands at jam spacing behind the vehicles still ahead of it on the link, moving up as each of
them crosses the stop line. Its position is

    x(t) = min(v (t - arrive), L - ahead(t) * l_eff / lanes),

where ahead(t) counts vehicles that entered the link before it and have not exited by t.
Both terms never decrease, x(exit) = L, and the vehicle is stationary whenever the second
term is the smaller. Edie's measures follow by integrating over each interval.

A stay is cut into segments at the exits of the vehicles ahead (the queue bound is constant
on each), and each segment into pieces at the period boundaries. ``add_stays`` does this
for a batch of one link's stays at once, in numpy: per stay and segment the arithmetic is
the scalar one, only the sums are taken in another order.
"""

from __future__ import annotations

import numpy as np

# the first fields of a per-period row (a list, see ``output``)
SAMPLED, DISTANCE, WAITING = range(3)


def empty_row(table: dict, k: int) -> list:
    """Add period ``k``'s row to a link's table, all zeros, and return it."""
    table[k] = entry = [0.0, 0.0, 0.0, 0, 0, 0, 0]
    return entry


def add_stays(table: dict, ahead: np.ndarray, arrive: np.ndarray, seen: np.ndarray, exit_: np.ndarray,
              end: np.ndarray, speed: float, length: float, spacing: float, period: float):
    """Add a batch of one link's stays, in FIFO order, to ``table`` (period index -> row);
    return each stay's stationary time and distance, and the exits a later stay may still
    find ahead.

    ``ahead`` holds the exit times of earlier stays that a stay of the batch may find ahead
    of it; ``exit_`` the batch's own exit times (inf for a vehicle still on the link),
    non-decreasing as FIFO makes them, and ``end`` when each trajectory ends (its exit, or
    the horizon). A stay finds ahead the earlier stays whose exit is later than ``seen``,
    the latest arrival so far (a vehicle arriving after another has not yet left finds it
    gone).
    """
    n = len(arrive)
    exits = np.concatenate([ahead, exit_])
    first_ahead = np.searchsorted(exits, seen, side="right")
    count = len(ahead) + np.arange(n) - first_ahead  # vehicles ahead at arrival
    # segments: stay i has count[i] + 1, from its arrival to the first exit ahead, ..., to its
    # end; none if it ends before it arrives (it arrived after the horizon)
    segments = np.where(end > arrive, count + 1, 0)
    stay = np.repeat(np.arange(n), segments)
    k = np.arange(len(stay)) - np.repeat(np.cumsum(segments) - segments, segments)
    position = first_ahead[stay] + k  # index in ``exits`` of the exit that closes segment k
    stay_end, stay_arrive = end[stay], arrive[stay]
    last = k == count[stay]
    stop = np.minimum(np.where(last, stay_end, exits[np.minimum(position, len(exits) - 1)]), stay_end)
    start = np.minimum(np.where(k == 0, stay_arrive, exits[position - 1]), stay_end)
    bound = length - (count[stay] - k) * spacing
    keep = stop > start
    stay, start, stop, bound, stay_arrive = stay[keep], start[keep], stop[keep], bound[keep], stay_arrive[keep]
    stand_from = np.maximum(start, stay_arrive + bound / speed)  # reaches the queue (or the stop line)
    # pieces: a segment's parts in each period it touches
    first = np.floor_divide(start, period).astype(np.int64)
    pieces = np.ceil(stop / period).astype(np.int64) - first
    piece = np.repeat(np.arange(len(start)), pieces)
    periods = first[piece] + (np.arange(len(piece)) - np.repeat(np.cumsum(pieces) - pieces, pieces))
    lo = np.maximum(start[piece], periods * period)
    hi = np.minimum(stop[piece], (periods + 1) * period)
    keep = hi > lo
    piece, periods, lo, hi = piece[keep], periods[keep], lo[keep], hi[keep]
    piece_stay = stay[piece]
    x_hi = np.minimum(speed * (hi - stay_arrive[piece]), bound[piece])
    # the position before each piece: the end of the stay's previous piece, 0 at its first
    x_lo = np.empty_like(x_hi)
    if len(x_hi):
        x_lo[0] = 0.0
        x_lo[1:] = np.where(piece_stay[1:] == piece_stay[:-1], x_hi[:-1], 0.0)
    moved = np.maximum(x_hi - x_lo, 0.0)
    standing = np.maximum(hi - np.maximum(lo, stand_from[piece]), 0.0)
    _add_to_rows(table, periods, hi - lo, moved, standing)
    later = exits[np.searchsorted(exits, seen[-1], side="right"):] if n else ahead
    return np.bincount(piece_stay, standing, minlength=n), np.bincount(piece_stay, moved, minlength=n), later


def _add_to_rows(table: dict, periods: np.ndarray, sampled: np.ndarray, moved: np.ndarray,
                 standing: np.ndarray) -> None:
    if not len(periods):
        return
    low = int(periods.min())
    index = periods - low
    sums = [np.bincount(index, weights) for weights in (sampled, moved, standing)]
    for offset in np.flatnonzero(np.bincount(index)):
        k = low + int(offset)
        entry = table.get(k) or empty_row(table, k)
        entry[SAMPLED] += float(sums[0][offset])
        entry[DISTANCE] += float(sums[1][offset])
        entry[WAITING] += float(sums[2][offset])
