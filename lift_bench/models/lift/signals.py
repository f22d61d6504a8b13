"""Fixed-time signal control of one movement: when may a head vehicle cross the stop line?"""

from __future__ import annotations

import math
from dataclasses import dataclass

GREEN = frozenset("GgOo")  # 'o'/'O': signal off, the movement is uncontrolled
GREEN_OR_YELLOW = GREEN | {"y", "Y"}


@dataclass(frozen=True)
class Signal:
    """Green windows of one movement, repeating every ``cycle`` seconds from ``offset``.

    ``windows`` are (start, end) pairs within one cycle, sorted; adjacent windows across
    the cycle boundary are merged when queried, so a green that wraps round counts as one
    green (one onset, one start-up reaction).
    """

    cycle: float
    offset: float
    windows: tuple[tuple[float, float], ...]

    @classmethod
    def from_phases(cls, phases, link_index: int, offset: float, yellow_is_green: bool) -> "Signal | None":
        """Build from SUMO (duration, state) phases; None if the movement is always green."""
        allowed = GREEN_OR_YELLOW if yellow_is_green else GREEN
        windows, t = [], 0.0
        for duration, state in phases:
            if state[link_index] in allowed:
                if windows and windows[-1][1] == t:
                    windows[-1] = (windows[-1][0], t + duration)
                else:
                    windows.append((t, t + duration))
            t += duration
        if windows == [(0.0, t)]:
            return None
        if t <= 0:  # a program without duration never lets anyone go
            return cls(cycle=1.0, offset=0.0, windows=())
        # offset modulo the cycle: the same greens, and no huge offset to lose precision in
        return cls(cycle=t, offset=offset % t, windows=tuple(windows))

    def _greens_from(self, t: float):
        """Merged absolute green windows (onset, end) that end after ``t``, in time order
        (none for a movement that is never green)."""
        if not self.windows:
            return
        k = math.floor((t - self.offset) / self.cycle) - 1
        pending = None
        while True:
            base = self.offset + k * self.cycle
            for start, end in self.windows:
                on, off = base + start, base + end
                if pending is not None and pending[1] == on:
                    pending = (pending[0], off)
                    continue
                if pending is not None and pending[1] > t:
                    yield pending
                pending = (on, off)
            k += 1

    def earliest_exit(self, t: float, ready: float, reaction: float) -> float:
        """Earliest time >= ``t`` at which a head vehicle may cross the stop line.

        It must be inside a green; a vehicle that reached the stop line (at ``ready``)
        before the green's onset was waiting at red and needs ``reaction`` seconds after
        the onset to start. A movement that is never green never lets it go (inf).
        """
        # ``_greens_from`` inlined (the engine's hottest call): the same windows, merged the
        # same way, in the same float arithmetic
        windows = self.windows
        if not windows:
            return math.inf
        offset, cycle = self.offset, self.cycle
        k = math.floor((t - offset) / cycle) - 1
        limit = 2 * len(windows) + 2
        checked = 0
        on = off = None
        while True:
            base = offset + k * cycle
            for start, end in windows:
                next_on = base + start
                if off is not None:
                    if off == next_on:
                        off = base + end
                        continue
                    if off > t:
                        earliest = max(t, on + reaction) if ready < on else max(t, on)
                        if earliest < off:
                            return earliest
                        if checked > limit:
                            raise ValueError("no green of this signal is longer than the reaction time")
                        checked += 1
                on, off = next_on, base + end
            k += 1

    def green_time(self, start: float, end: float) -> float:
        """Seconds of green within [start, end] (the lwr model's share of a step)."""
        total = 0.0
        for on, off in self._greens_from(start):
            if on >= end:
                return total
            total += max(0.0, min(off, end) - max(on, start))
        return total

    def onset(self, t: float) -> float:
        """Onset of the green that ``t`` lies in (or of the next one; inf if none)."""
        for on, _ in self._greens_from(t):
            return on
        return math.inf

    def longest_green(self) -> float:
        """The longest merged green window (a green across the cycle boundary counts once)."""
        lengths = [end - start for start, end in self.windows]
        if len(self.windows) > 1 and self.windows[0][0] == 0.0 and self.windows[-1][1] == self.cycle:
            lengths.append(lengths.pop(0) + lengths.pop())
        return max(lengths, default=0.0)

    def is_green(self, t: float) -> bool:
        pos = (t - self.offset) % self.cycle
        return any(start <= pos < end for start, end in self.windows)
