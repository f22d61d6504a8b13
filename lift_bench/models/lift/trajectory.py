"""Where a LIFT vehicle is on its link between arrival and stop-line crossing.

LIFT has no positions, so the edge measures need a trajectory consistent with the model:
the vehicle drives at free speed from the upstream end until it reaches the queue, then
stands at jam spacing behind the vehicles still ahead of it on the link, moving up as each of
them crosses the stop line. Its position is

    x(t) = min(v (t - arrive), L - ahead(t) * l_eff / lanes),

where ahead(t) counts vehicles that entered the link before it and have not exited by t.
Both terms never decrease, x(exit) = L, and the vehicle is stationary whenever the second
term is the smaller. Edie's measures follow by integrating over each interval.
"""

from __future__ import annotations

import math


def interval_sums(arrive, end, speed, length, spacing, ahead_exits, period):
    """Per-interval (index, time on link, distance, stationary time) of one stay.

    ``end`` is the exit time (or the horizon if still on the link); ``ahead_exits`` the
    sorted exit times of the vehicles ahead of it that were still on the link at ``arrive``
    (math.inf for those that had not exited by the horizon).
    """
    sums: dict[int, list[float]] = {}
    ahead = len(ahead_exits)
    start, position = arrive, 0.0
    for k in range(ahead + 1):
        if k < ahead:
            exit_k = ahead_exits[k]
            stop = exit_k if exit_k <= end else end
        else:
            stop = end
        if stop > start:
            bound = length - (ahead - k) * spacing
            i = int(start // period)
            if (i + 1) * period >= stop:
                # the whole segment in one period, the common case in a queue: ``_segment``
                # inlined, with min and max written out (x if x <= y else y is min(x, y))
                reach = arrive + bound / speed
                stand_from = start if start >= reach else reach
                lo = i * period
                lo = start if start >= lo else lo
                hi = stop  # <= (i + 1) * period
                if hi > lo:
                    free = speed * (hi - arrive)
                    x_hi = free if free <= bound else bound
                    entry = sums.get(i)
                    if entry is None:
                        entry = sums[i] = [0.0, 0.0, 0.0]
                    entry[0] += hi - lo
                    moved = x_hi - position
                    entry[1] += moved if moved >= 0.0 else 0.0
                    standing = hi - (lo if lo >= stand_from else stand_from)
                    entry[2] += standing if standing >= 0.0 else 0.0
                    position = x_hi
            else:
                position = _segment(sums, arrive, start, stop, speed, bound, period, position)
        if stop >= end:
            break
        if stop > start:
            start = stop
    return sums


def _segment(sums, arrive, start, stop, speed, bound, period, position):
    """Add [start, stop), with a constant queue bound, to the per-interval sums.

    ``position`` is where the vehicle was just before ``start``: the move up by one spacing
    when a vehicle ahead exits is counted in the interval where it happens. Returns the
    position at ``stop``.
    """
    stand_from = max(start, arrive + bound / speed)  # reaches the queue (or the stop line)
    first, last = int(start // period), int(math.ceil(stop / period)) - 1
    for i in range(first, last + 1):
        lo, hi = max(start, i * period), min(stop, (i + 1) * period)
        if hi <= lo:
            continue
        x_hi = min(speed * (hi - arrive), bound)
        entry = sums.setdefault(i, [0.0, 0.0, 0.0])
        entry[0] += hi - lo
        entry[1] += max(0.0, x_hi - position)
        entry[2] += max(0.0, hi - max(lo, stand_from))
        position = x_hi
    return position
