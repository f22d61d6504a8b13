"""Where a LIFT vehicle is on its link between arrival and stop-line crossing.

LIFT has no positions, so the edge measures need a trajectory consistent with the model:
the vehicle drives at free speed from the upstream end until it reaches the queue, then
stands at jam spacing behind the vehicles still ahead of it on the link, moving up as each of
them crosses the stop line. Its position is

    x(t) = min(v (t - arrive), L - ahead(t) * l_eff / lanes),

where ahead(t) counts vehicles that entered the link before it and have not exited by t,
and L is where the queue ends: the link's length, less its ``stop_offset`` where micro's
first vehicle stands that far before a signal's line. Both terms never decrease, x(exit) =
L, and the vehicle is stationary whenever the second term is the smaller. Edie's measures
follow by integrating over each interval; while the second term is negative the vehicle
stands upstream of the link, on the junction's internal lane, and no edge counts it.

A stay is cut into segments at the exits of the vehicles ahead (the queue bound is constant
on each), and each segment into pieces at the period boundaries. ``add_stays`` does this
for a batch of one link's stays at once, in numpy: per stay and segment the arithmetic is
the scalar one, only the sums are taken in another order.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# the first fields of a per-period row (see ``output``), of ROW_FIELDS
SAMPLED, DISTANCE, WAITING = range(3)
ROW_FIELDS = 7


class RowSums:
    """Per (link, period) sums of a row's ``ROW_FIELDS`` fields, added a batch of arrays at a
    time (``add``), summed in numpy (``compact``), and read as columns at the end
    (``rows``): no Python pass per (link, period) key at all, where adding each batch
    into per-link tables took one per batch and field (a fifth of LIFT's time on a city)."""

    def __init__(self, periods: int):
        self.width = periods  # key = link index * width + period index
        self._keys, self._values = np.empty(0, np.int64), np.empty((0, ROW_FIELDS))
        self._batch: list = []  # (keys, field, values: None counts one per key)

    def add(self, link: np.ndarray, periods: np.ndarray, *fields) -> None:
        """Add, per (link, period), each (field, values) of ``fields``; values None count."""
        if len(periods):
            keys = link.astype(np.int64) * self.width + periods
            self._batch += [(keys, f, values) for f, values in fields]

    def compact(self) -> None:
        """Sum the batches added since into the kept sums."""
        if not self._batch:
            return
        keys, inverse = np.unique(np.concatenate([self._keys, *(k for k, _, _ in self._batch)]), return_inverse=True)
        values = np.zeros((len(keys), ROW_FIELDS))
        values[inverse[:len(self._keys)]] = self._values
        at = len(self._keys)
        for batch_keys, f, weights in self._batch:
            values[:, f] += np.bincount(inverse[at:at + len(batch_keys)], weights, minlength=len(keys))
            at += len(batch_keys)
        self._keys, self._values, self._batch = keys, values, []

    def rows(self) -> "LinkRows":
        """Every (link, period) with any sum, as arrays."""
        self.compact()
        return LinkRows(self._keys // self.width, self._keys % self.width, self._values)


class LinkRows(NamedTuple):
    """Per-period rows as columns: ``link`` (index of the row's link or edge in the order
    its producer names), ``period`` (index), ``values`` (one row of ``ROW_FIELDS`` each)."""

    link: np.ndarray
    period: np.ndarray
    values: np.ndarray


def add_stays(rows: RowSums, exits: np.ndarray, link: np.ndarray, first_ahead: np.ndarray, own: np.ndarray,
              arrive: np.ndarray, end: np.ndarray, speed: np.ndarray, length: np.ndarray, spacing: np.ndarray,
              period: float):
    """Add a batch of stays, of any links, to ``rows``; return each stay's stationary time
    and distance.

    ``exits`` holds, link after link, the exit times a stay of the batch may find ahead of
    it: those of earlier stays of its link, then the batch's own (inf for a vehicle still on
    the link), non-decreasing per link as FIFO makes them. Per stay: its link (index into
    ``rows``' links), ``first_ahead`` the index in ``exits`` of the first exit ahead of it (the
    earlier stays whose exit is later than the latest arrival on its link so far: a vehicle
    arriving after another has not yet left finds it gone), ``own`` that of its own exit,
    ``end`` when its trajectory ends (its exit, or the horizon), and its link's speed,
    length and jam spacing.
    """
    n = len(arrive)
    count = own - first_ahead  # vehicles ahead at arrival
    # segments: stay i has count[i] + 1, from its arrival to the first exit ahead, ..., to its
    # end; none if it ends before it arrives (it arrived after the horizon)
    segments = np.where(end > arrive, count + 1, 0)
    stay = np.repeat(np.arange(n), segments)
    k = np.arange(len(stay)) - np.repeat(np.cumsum(segments) - segments, segments)
    position = first_ahead[stay] + k  # index in ``exits`` of the exit that closes segment k
    stay_end, stay_arrive = end[stay], arrive[stay]
    last = k == count[stay]
    stop = np.minimum(np.where(last, stay_end, exits[np.minimum(position, len(exits) - 1)]), stay_end)
    start = np.minimum(np.where(k == 0, stay_arrive, exits[np.maximum(position - 1, 0)]), stay_end)
    bound = length[stay] - (count[stay] - k) * spacing[stay]
    keep = stop > start
    stay, start, stop, bound, stay_arrive = stay[keep], start[keep], stop[keep], bound[keep], stay_arrive[keep]
    stay_speed = speed[stay]
    stand_from = np.maximum(start, stay_arrive + bound / stay_speed)  # reaches the queue (or the stop line)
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
    x_hi = np.minimum(stay_speed[piece] * (hi - stay_arrive[piece]), bound[piece])
    # the position before each piece: the end of the stay's previous piece, 0 at its first
    x_lo = np.empty_like(x_hi)
    if len(x_hi):
        x_lo[0] = 0.0
        x_lo[1:] = np.where(piece_stay[1:] == piece_stay[:-1], x_hi[:-1], 0.0)
    moved = np.maximum(x_hi - x_lo, 0.0)
    standing = np.maximum(hi - np.maximum(lo, stand_from[piece]), 0.0)
    # a vehicle whose place in the queue is upstream of the link (a link of a few metres holds
    # more than fit on it: ``network.capacity_storage``) stands before it, on the junction's
    # internal lane, which SUMO's edgeData counts on no edge: its link's sums leave that time
    # out, its own (waiting, time loss) keep it
    on = bound[piece] >= 0.0
    rows.add(link[piece_stay[on]], periods[on], (SAMPLED, (hi - lo)[on]), (DISTANCE, moved[on]),
             (WAITING, standing[on]))
    return np.bincount(piece_stay, standing, minlength=n), np.bincount(piece_stay, moved, minlength=n)
