"""Fixed-time signal control of one movement: when may a head vehicle cross the stop line?"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

GREEN = frozenset("GgOo")  # 'o'/'O': signal off, the movement is uncontrolled
GREEN_OR_YELLOW = GREEN | {"y", "Y"}


@dataclass(frozen=True, slots=True)
class Signal:
    """Green windows of one movement, repeating every ``cycle`` seconds from ``offset``.

    ``windows`` are (start, end) pairs within one cycle, sorted. ``greens`` is the table the
    look-ups use, built once: the same windows with a green that wraps round the cycle
    boundary merged into one (one onset, one start-up reaction), as (start, end, cycles)
    where the green ends ``cycles`` (0 or 1) cycles after the one it starts in.
    """

    cycle: float
    offset: float
    windows: tuple[tuple[float, float], ...]
    # the longest start-up reaction a head may take here (inf: the engine's); a movement
    # whose every green is too short for the engine's reaction gets a shorter one
    # (``fitted``), else its stopped vehicles could never leave
    startup: float = math.inf
    greens: tuple[tuple[float, float, int], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        greens = [(start, end, 0) for start, end in self.windows]
        if len(greens) > 1 and greens[0][0] == 0.0 and greens[-1][1] == self.cycle:
            first, last = greens.pop(0), greens.pop()
            greens.append((last[0], first[1], 1))
        object.__setattr__(self, "greens", tuple(greens))

    @classmethod
    def from_phases(cls, phases, link_index: int, offset: float, yellow_green: float) -> "Signal | None":
        """Build from SUMO (duration, state) phases; None if the movement is always green.
        ``yellow_green``: the seconds of a yellow right after a green that count as green
        (0: none; inf: every yellow, ``yellow_is_green``)."""
        if yellow_green == math.inf:
            return cls.of_states(phases, link_index, offset, GREEN_OR_YELLOW)
        return cls.of_states(phases, link_index, offset, GREEN, yellow_green)

    @classmethod
    def of_states(cls, phases, link_index: int, offset: float, allowed, yellow_green: float = 0.0) -> "Signal | None":
        """The windows in which ``link_index``'s state is one of ``allowed``, each followed by
        up to ``yellow_green`` seconds of the yellow after it; None if always."""
        windows, t = [], 0.0
        for duration, state in phases:
            if state[link_index] in allowed:
                if windows and windows[-1][1] == t:
                    windows[-1] = (windows[-1][0], t + duration)
                else:
                    windows.append((t, t + duration))
            elif state[link_index] in "yY" and yellow_green > 0 and windows and windows[-1][1] == t:
                windows[-1] = (windows[-1][0], t + min(duration, yellow_green))
            t += duration
        if windows == [(0.0, t)]:
            return None
        if t <= 0:  # a program without duration never lets anyone go
            return cls(cycle=1.0, offset=0.0, windows=())
        # offset modulo the cycle: the same greens, and no huge offset to lose precision in
        return cls(cycle=t, offset=offset % t, windows=tuple(windows))

    def _greens_from(self, t: float):
        """Absolute green windows (onset, end) that end after ``t``, in time order (none for
        a movement that is never green). The search starts one cycle back, where a green
        that wraps round may begin."""
        if not self.greens:
            return
        offset, cycle = self.offset, self.cycle
        k = math.floor((t - offset) / cycle) - 1
        while True:
            base = offset + k * cycle
            for start, end, cycles in self.greens:
                off = (base if not cycles else offset + (k + 1) * cycle) + end
                if off > t:
                    yield base + start, off
            k += 1

    def exit_window(self, t: float, ready: float, reaction: float) -> tuple[float, float, float]:
        """(earliest time >= ``t`` at which a head vehicle may cross the stop line, onset
        and end of the green it crosses in).

        It must be inside a green; a vehicle that reached the stop line (at ``ready``)
        before the green's onset was waiting at red and needs ``reaction`` seconds after
        the onset to start. A movement that is never green never lets it go (inf). At most
        two cycles are looked at, unless every green is shorter than the reaction.
        """
        greens = self.greens
        if not greens:
            return math.inf, math.inf, math.inf
        offset, cycle = self.offset, self.cycle
        k = math.floor((t - offset) / cycle) - 1
        checked, limit = 0, 2 * len(greens) + 2
        while True:  # ``_greens_from`` inlined: the engine's hottest call
            base = offset + k * cycle
            for start, end, cycles in greens:
                off = (base if not cycles else offset + (k + 1) * cycle) + end
                if off > t:
                    on = base + start
                    lower = on + reaction if ready < on else on
                    earliest = t if t >= lower else lower
                    if earliest < off:
                        return earliest, on, off
                    if checked > limit:
                        raise ValueError("no green of this signal is longer than the reaction time")
                    checked += 1
            k += 1

    def fitted(self, reaction: float, dt: float) -> "Signal":
        """This signal, or, if its longest green is no longer than ``reaction`` plus one step
        ``dt`` (a stopped head could never start), one whose start-up reaction is half of
        what that green leaves after a step."""
        longest = self.longest_green()
        if longest <= 0 or longest > reaction + dt:
            return self
        return dataclasses.replace(self, startup=max(0.0, (longest - dt) / 2))

    def green_time(self, start: float, end: float) -> float:
        """Seconds of green within [start, end] (the lwr model's share of a step)."""
        total = 0.0
        for on, off in self._greens_from(start):
            if on >= end:
                return total
            total += max(0.0, min(off, end) - max(on, start))
        return total

    def longest_green(self) -> float:
        """The longest green (one that wraps round the cycle boundary counts once)."""
        return max((end - start + cycles * self.cycle for start, end, cycles in self.greens), default=0.0)

    def is_green(self, t: float) -> bool:
        pos = (t - self.offset) % self.cycle
        return any(start <= pos < end for start, end in self.windows)
