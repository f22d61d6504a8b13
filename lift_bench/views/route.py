"""A route through a run's network, as the time-space views place vehicles and edges on it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Route:
    """Edges along a route and where each starts and ends (m from the route's start)."""

    edges: tuple[str, ...]
    starts: tuple[float, ...]
    ends: tuple[float, ...]
