"""lwr's node model: which links meet at a junction, and how much each incoming link may
send into the links after it at a step.

Pure functions of the engine's per-step numbers: ``nodes`` groups links by the junction
they lead into, ``shares`` is an incoming link's flow composition, ``capacity_proportional``
is Tampere et al.'s (2011) node model, and ``yield_capacity`` the capacity of a movement
that yields (a capacity curve or Harders' formula).
"""

from __future__ import annotations

import numpy as np

from ..lift.priority import lane_capacity

EPS = 1e-9
NO_LINK = -1  # a route's end: the network's exit, which never restricts


def yield_capacity(kind: str, gaps: dict, curves: dict):
    """The capacity (veh/s per lane) of a yielding movement of ``kind`` against its foes'
    flow (veh/s): its capacity curve (``curves[kind]``: major flows, capacities, veh/s;
    linear between, held beyond), else Harders' formula with its ``gaps``
    (``priority.lane_capacity``, LIFT's gates')."""
    critical_gap, follow_up = gaps[kind][:2]
    return lane_capacity(critical_gap, follow_up, curves.get(kind, ()))


def shares(pieces, total: float) -> dict:
    shares: dict = {}
    for part, _, _, nxt in pieces:
        shares[nxt] = shares.get(nxt, 0.0) + part / total
    return shares


def capacity_proportional(demand: dict, shares: dict, room, weight: dict) -> dict:
    """Tampère et al.'s (2011) node model with capacity-proportional priorities.

    Repeatedly take the most restrictive outgoing link j* (least room per unit of weighted
    demand towards it). Incoming links whose demand fits in their share a_j* * C_i get all
    of it; if none does, every incoming link using j* gets exactly its share, and j* is
    done. FIFO: an incoming link's flow keeps its composition ``shares``. NO_LINK is the
    network's exit, which never restricts.
    """
    flows: dict = {}
    active = sorted(demand)
    left = {j: room[j] for s in shares.values() for j in s if j != NO_LINK}
    outs = sorted(left)
    while active:
        ratio = {}
        for j in outs:
            weighted = sum(weight[i] * shares[i].get(j, 0.0) for i in active)
            if weighted > EPS:
                ratio[j] = max(left[j], 0.0) / weighted
        if not ratio:
            for i in active:
                flows[i] = demand[i]
            break
        worst = min(ratio, key=lambda j: (ratio[j], j))
        users = [i for i in active if shares[i].get(worst, 0.0) > 0]
        fits = [i for i in users if demand[i] <= ratio[worst] * weight[i] + EPS]
        chosen = fits or users
        for i in chosen:
            flows[i] = demand[i] if fits else ratio[worst] * weight[i]
            for j, share in shares[i].items():
                if j != NO_LINK:
                    left[j] -= flows[i] * share
        active = [i for i in active if i not in chosen]
        if not fits:
            outs.remove(worst)
    return flows


def nodes(n: int, sources: np.ndarray, targets: np.ndarray) -> tuple[list[int], list[list[int]]]:
    """Links grouped by the junction they lead into: the approaches that share an outgoing
    link compete for it (connected through movements); a link with no movement is alone.
    (each link's group, the groups' links in order)."""
    parent = list(range(n))

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    first_into: dict = {}
    for a, b in zip(sources.tolist(), targets.tolist()):
        if b in first_into:
            parent[find(a)] = find(first_into[b])
        else:
            first_into[b] = a
    roots = sorted({find(i) for i in range(n)})
    number = {root: g for g, root in enumerate(roots)}
    group_of = [number[find(i)] for i in range(n)]
    groups: list[list[int]] = [[] for _ in roots]
    for i in range(n):
        groups[group_of[i]].append(i)
    return group_of, groups
