"""A plain, one-stay-at-a-time computation of LIFT's edge sums, to check the numpy batches
of ``lift.trajectory`` against (it is the code they replaced, sums as it took them).

For each stay, in FIFO order per link: the vehicle drives at free speed from its arrival
until it reaches the queue, then stands behind the vehicles still ahead of it, moving up one
spacing as each of them leaves (``lift.trajectory``'s docstring has the model).
"""

from __future__ import annotations

import math
from collections import deque


def reference_sums(network, visits_per_link: dict, horizon: float, period: float, on_link_at_horizon: dict):
    """{link: {period: [sampled, distance, waiting]}} and {vehicle: [waiting, time loss]}."""
    tables, per_vehicle = {}, {}
    for lid, visits in visits_per_link.items():
        spec = network.links[lid]
        spacing = network.effective_length / spec.lanes
        table, exits = tables.setdefault(lid, {}), deque()
        still_on = {id(v) for v in on_link_at_horizon.get(lid, ())}
        for visit in visits:
            exit_time = math.inf if id(visit) in still_on else visit.exit
            if visit.arrive < horizon:
                while exits and exits[0] <= visit.arrive:
                    exits.popleft()
                end = min(exit_time, horizon)
                own = per_vehicle.setdefault(visit.vehicle, [0.0, 0.0])
                for k, (time, dist, stand) in _stay(visit.arrive, end, spec.speed, spec.length, spacing,
                                                    list(exits), period).items():
                    row = table.setdefault(k, [0.0, 0.0, 0.0])
                    row[0] += time
                    row[1] += dist
                    row[2] += stand
                    own[0] += stand
                    own[1] += time - dist / spec.speed
            exits.append(exit_time)
    return tables, per_vehicle


def _stay(arrive, end, speed, length, spacing, ahead_exits, period):
    sums: dict[int, list[float]] = {}
    ahead = len(ahead_exits)
    start, position = arrive, 0.0
    for k in range(ahead + 1):
        stop = min(ahead_exits[k], end) if k < ahead else end
        if stop > start:
            bound = length - (ahead - k) * spacing
            stand_from = max(start, arrive + bound / speed)
            for i in range(int(start // period), int(math.ceil(stop / period))):
                lo, hi = max(start, i * period), min(stop, (i + 1) * period)
                if hi <= lo:
                    continue
                x_hi = min(speed * (hi - arrive), bound)
                entry = sums.setdefault(i, [0.0, 0.0, 0.0])
                entry[0] += hi - lo
                entry[1] += max(0.0, x_hi - position)
                entry[2] += max(0.0, hi - max(lo, stand_from))
                position = x_hi
            start = stop
        if stop >= end:
            break
    return sums
