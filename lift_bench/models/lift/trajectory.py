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
on each), and each segment is added straight into the link's per-period rows: no
intermediate table per stay, since this runs once per vehicle and link.
"""

from __future__ import annotations

import math
from itertools import chain

# the first fields of a per-period row (a list, see ``output``)
SAMPLED, DISTANCE, WAITING = range(3)


def empty_row(table: dict, k: int) -> list:
    """Add period ``k``'s row to a link's table, all zeros, and return it."""
    table[k] = entry = [0.0, 0.0, 0.0, 0, 0, 0, 0]
    return entry


def add_stay(table: dict, arrive, end, speed, length, spacing, ahead_exits, period) -> tuple[float, float]:
    """Add one stay's time on the link, distance and stationary time to ``table`` (period
    index -> row); return its stationary time and its distance, x(end).

    ``end`` is the exit time (or the horizon if still on the link); ``ahead_exits`` the
    sorted exit times of the vehicles ahead of it that were still on the link at ``arrive``
    (math.inf for those that had not exited by the horizon). After the last of them, the
    bound is the stop line.
    """
    start, position, standing = arrive, 0.0, 0.0
    ahead = len(ahead_exits)
    for exit_k in chain(ahead_exits, _STOP_LINE):
        stop = exit_k if exit_k <= end else end
        if stop > start:
            bound = length - ahead * spacing
            i = int(start // period)
            if (i + 1) * period >= stop:
                # the whole segment in one period, the common case in a queue: ``_segment``
                # inlined, with min and max written out (x if x <= y else y is min(x, y))
                reach = arrive + bound / speed
                stand_from = start if start >= reach else reach
                lo = i * period
                lo = start if start >= lo else lo
                if stop > lo:
                    free = speed * (stop - arrive)
                    x_hi = free if free <= bound else bound
                    entry = table.get(i) or empty_row(table, i)
                    entry[SAMPLED] += stop - lo
                    if x_hi > position:
                        entry[DISTANCE] += x_hi - position
                    stood = stop - (lo if lo >= stand_from else stand_from)
                    if stood > 0.0:
                        entry[WAITING] += stood
                        standing += stood
                    position = x_hi
            else:
                position, stood = _segment(table, arrive, start, stop, speed, bound, period, position)
                standing += stood
            start = stop
        if stop >= end:
            break
        ahead -= 1
    return standing, position


_STOP_LINE = (math.inf,)  # after the vehicles ahead: the segment up to ``end``


def _segment(table, arrive, start, stop, speed, bound, period, position):
    """Add [start, stop), with a constant queue bound, to the per-period rows; return the
    position at ``stop`` and the stationary time.

    ``position`` is where the vehicle was just before ``start``: the move up by one spacing
    when a vehicle ahead exits is counted in the interval where it happens.
    """
    stand_from = max(start, arrive + bound / speed)  # reaches the queue (or the stop line)
    first, last = int(start // period), int(math.ceil(stop / period)) - 1
    standing = 0.0
    for i in range(first, last + 1):
        lo, hi = i * period, (i + 1) * period
        lo = start if start >= lo else lo
        hi = stop if stop <= hi else hi
        if hi <= lo:
            continue
        free = speed * (hi - arrive)
        x_hi = free if free <= bound else bound
        entry = table.get(i) or empty_row(table, i)
        entry[SAMPLED] += hi - lo
        if x_hi > position:
            entry[DISTANCE] += x_hi - position
        stood = hi - (lo if lo >= stand_from else stand_from)
        if stood > 0.0:
            entry[WAITING] += stood
            standing += stood
        position = x_hi
    return position, standing
