"""The time a vehicle loses to its own kinematics, at its accel and decel: braking to a
movement's lower speed and accelerating after it (``speed_change_delay``, spread where it
happens by ``speed_change_spread``), starting from a queue at a red (``queue_start_spread``),
how long before the stop line it can no longer stop for a yellow (``unstoppable_time``), and
how long after its front its rear crosses the line (``rear_clear_time``), and where on a
route each of its movements' speed changes costs it time (``route_delays``).
Pure formulas: the network reader and the engine apply them.
"""

from __future__ import annotations

import math


def unstoppable_time(approach: float, through: float, decel: float) -> float:
    """How long before the stop line a vehicle can no longer stop at ``decel`` (m/s^2): the
    seconds it takes from its braking distance v^2 / 2b at its link's speed ``approach`` to the
    line, braking to the movement's speed ``through`` over the last (v^2 - u^2) / 2b metres:
    u^2 / (2 b v) + (v - u) / b; v / 2b straight on. A vehicle that reaches the line within
    that time of the yellow's onset goes on, as SUMO micro's do (1.54 s at 13.89 m/s and
    4.5 m/s^2, 1.82 s through an 8 m/s left turn)."""
    v = approach
    u = min(through, v)
    return u * u / (2.0 * decel * v) + (v - u) / decel


def queue_start_spread(speed: float, accel: float, position: int, effective_length: float,
                       lengths) -> list[float]:
    """The time a vehicle that left a queue at a red loses after the stop line, accelerating
    at ``accel`` to its movement's ``speed`` u from the speed it reached over the
    ``position`` jam spacings it stood behind the line (per lane), v = sqrt(2a position
    l_eff): (u - v)^2 / 2au in all, 2.7 s for the first at 13.89 m/s and 2.6 m/s^2, 0.8 s
    for the second, nothing from the sixth (the start-up headways are the stop line's part),
    spread over ``lengths`` (the junction's internal lane, then the link after it) as
    ``speed_change_spread`` spreads it: over a 12 m internal lane the first loses 2.2 s of
    its 2.7 s in the junction, the rest on the link after it."""
    if speed == math.inf:
        return [0.0] * len(lengths)
    return speed_change_spread(lengths, speed, math.sqrt(2.0 * accel * position * effective_length), accel)


def rear_clear_time(length: float, speed: float, accel: float | None, distance: float = math.inf) -> float:
    """Seconds from a vehicle's front crossing the stop line to its rear crossing it: its
    ``length`` at ``speed``, or, for one that started from a standstill ``distance`` metres
    before the line, that plus what accelerating at ``accel`` from the speed it reached
    there, sqrt(2 a d), to ``speed`` costs over those metres (``speed_change_loss``; m, m/s,
    m/s^2). 0.36 s for 5 m at 13.89 m/s; 1.27 s for the first of a queue standing 1 m back
    at 2.6 m/s^2, 0.66 s for the second, 7.5 m further back."""
    if accel is None or distance == math.inf:
        return length / speed
    return length / speed + speed_change_loss(length, speed, math.sqrt(2.0 * accel * distance), accel)


def speed_change_delay(before: float, through: float, after: float, accel: float, decel: float) -> float:
    """The time a vehicle loses passing a movement at free flow: braking from ``before`` (its
    link's speed) to the slowest of the three at rate ``decel``, accelerating to ``after``
    at ``accel`` (m/s, m/s^2): (v1 - v)^2 / (2 b v1) + (v2 - v)^2 / (2 a v2). SUMO micro's
    lone vehicles lose this (1.2 s through a 6.5 m/s right turn from 13.9 m/s)."""
    slowest = min(before, through, after)
    return (before - slowest) ** 2 / (2 * decel * before) + (after - slowest) ** 2 / (2 * accel * after)


def speed_change_spread(lengths, fast: float, slow: float, rate: float) -> list[float]:
    """The time a speed change between ``fast`` and ``slow`` at ``rate`` (m/s, m/s^2) costs
    on each of the stretches of ``lengths`` metres that follow one another away from its
    slowest point (braking: the links back from the stop line, the movement's own first;
    accelerating: the links on from the junction); what lies beyond the last stays on it.
    The change takes (u^2 - v^2) / 2r metres; over its x metres nearest the slowest point it
    costs (sqrt(v^2 + 2 r x) - v) / r - x / u, most of it where the vehicle is slowest. SUMO's
    vehicles brake before a link of a few metres, not on it, and on the links before that:
    charged all at the stop line, a 5 m edge before a turn held them four times as long as
    micro's, and charged all on the link before, a 0.25 m edge before a 22 m/s road's right
    turn held each vehicle a second, where micro's front is on it for 0.01 s."""
    out = [0.0] * len(lengths)
    if fast <= slow or not out:
        return out
    covered, span = 0.0, (fast * fast - slow * slow) / (2.0 * rate)
    for k, length in enumerate(lengths):
        out[k] = speed_change_loss(covered + length, fast, slow, rate) - speed_change_loss(covered, fast, slow, rate)
        covered += length
        if covered >= span:
            return out
    out[-1] += speed_change_loss(span, fast, slow, rate) - speed_change_loss(covered, fast, slow, rate)
    return out


def speed_change_loss(x: float, fast: float, slow: float, rate: float) -> float:
    """The time a speed change between ``fast`` and ``slow`` at ``rate`` costs over its ``x``
    metres nearest the slowest point, against driving them at ``fast``: (sqrt(v^2 + 2 r x) -
    v) / r - x / u, x at most the (u^2 - v^2) / 2r metres the change takes; 0 if ``slow``
    is not slower."""
    if fast <= slow:
        return 0.0
    x = min(x, (fast * fast - slow * slow) / (2.0 * rate))
    return (math.sqrt(slow * slow + 2.0 * rate * x) - slow) / rate - x / fast


def route_delays(turns: list, lengths: list[float]) -> tuple[float, ...]:
    """Per link of a route whose movements are ``turns`` (the engine's Turns: ``delay``,
    ``braking``, ``accelerating``) and whose links are ``lengths`` m long, the time its
    vehicle loses on it: a yielding movement's approach on its own link,
    and each movement's braking spread over the links back from its stop line and its
    accelerating over the links on from the junction, as far as each takes
    (``speed_change_spread``; what would fall before the first link or after the last
    stays on it)."""
    delays = [0.0] * len(lengths)
    for i, turn in enumerate(turns):
        delays[i] += turn.delay
        if turn.braking is not None:
            for k, loss in zip(range(i, -1, -1), speed_change_spread(lengths[i::-1], *turn.braking)):
                delays[k] += loss
        if turn.accelerating is not None:
            for k, loss in enumerate(speed_change_spread(lengths[i + 1:], *turn.accelerating), start=i + 1):
                delays[k] += loss
    return tuple(delays)
