"""From measured micro behaviour to model parameters (calibrate writes them as a preset)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..presets import LiftParams, ModelParams
from . import estimators as est
from .estimators import Estimate, Green


@dataclass(frozen=True)
class Measured:
    saturation_headway: Estimate  # s, after the first few vehicles of a green
    vehicles_per_green: Estimate
    first_lost_time: Estimate  # s, first crossing after the onset
    saturation_intercept: Estimate  # s, start of the saturated discharge line
    yellow_crossings: Estimate  # crossings per green after the green ended
    yellow_latest: float  # s into the yellow of the latest crossing
    wave_speed: Estimate  # m/s, per green
    wave_speed_pooled: float  # m/s, one fit over every green
    stop_offset: Estimate  # m, front of the first standing vehicle to the stop line
    jam_spacing: Estimate  # m, front to front in the standing queue

    def as_dict(self) -> dict:
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = value.as_dict() if isinstance(value, Estimate) else round(float(value), 3)
        return out


def measure(greens: list[Green], skip: int = 4) -> Measured:
    headway = est.saturation_headway(greens, skip)
    yellow, latest = est.yellow_use(greens)
    wave, pooled, _ = est.wave_speed(greens, min_vehicles=skip + 1)
    offset, spacing = est.standing_queue(greens)
    return Measured(
        saturation_headway=headway,
        vehicles_per_green=est.vehicles_per_green(greens),
        first_lost_time=est.startup_lost_time(greens),
        saturation_intercept=est.saturation_intercept(greens, headway.mean, skip),
        yellow_crossings=yellow,
        yellow_latest=latest,
        wave_speed=wave,
        wave_speed_pooled=pooled,
        stop_offset=offset,
        jam_spacing=spacing,
    )


def derive(measured: Measured, base: ModelParams, effective_length: float, speed: float,
           green: float | None, yellow: float, meso_served: float | None = None) -> tuple[ModelParams, dict]:
    """Calibrated parameters (micro unchanged) and the reasons for the choices made.

    Each LIFT parameter is the micro quantity its rule names: tau_f = saturation headway;
    reaction = the first vehicle's lost time (LIFT's first vehicle crosses at onset +
    reaction); tau_j = l_eff / w; stop_offset = where the first standing vehicle stops, so
    LIFT stores what micro stores; the yellow counts as green if that brings the vehicles a
    LIFT green serves closer to micro's mean (``green`` None: unsignalized, no yellow).
    MESO: tauff = taufj = taujf are net time gaps (SUMO adds l_eff / v itself) of a gross
    headway that serves micro's vehicles per green the way MESO passes a signal: MESO was run
    on the same test network at the saturation headway and served ``meso_served`` per green,
    so it passes for meso_served x tau_f seconds per cycle, and the headway is that time over
    micro's vehicles per green (unsignalized: the saturation headway itself). taujj = the
    time a space needs per vehicle length, tau_j, as SUMO documents it (Eissfeldt's jam-jam
    wait is taujj per vehicle of the downstream queue; meso-LTM uses it the same way).
    """
    tau_f = measured.saturation_headway.mean
    tau_j = effective_length / measured.wave_speed_pooled
    reaction = max(0.0, measured.first_lost_time.mean)
    reasons = {}
    yellow_is_green = False
    if green is not None:
        without = est.served_per_green(green, reaction, tau_f)
        with_yellow = est.served_per_green(green + yellow, reaction, tau_f)
        target = measured.vehicles_per_green.mean
        yellow_is_green = abs(with_yellow - target) < abs(without - target)
        reasons["yellow_is_green"] = (
            f"micro serves {target:.2f} per green; LIFT would serve {without} without the yellow "
            f"and {with_yellow} with it"
        )
    meso_headway = tau_f
    if green is not None and meso_served:
        passing = meso_served * tau_f
        meso_headway = passing / measured.vehicles_per_green.mean
        reasons["meso_headway"] = (
            f"at the saturation headway {tau_f:.3f} s MESO served {meso_served:.2f} per green, i.e. "
            f"it passes for {passing:.1f} s a cycle; {measured.vehicles_per_green.mean:.2f} vehicles "
            f"in that time need {meso_headway:.3f} s each"
        )
    net_gap = meso_headway - effective_length / speed
    lift = LiftParams(tau_f=round(tau_f, 3), tau_j=round(tau_j, 3), reaction=round(reaction, 3),
                      dt=base.lift.dt if base.lift else 0.25, yellow_is_green=yellow_is_green,
                      stop_offset=round(measured.stop_offset.mean, 3))
    meso = dataclasses.replace(base.meso, tauff=round(net_gap, 3), taufj=round(net_gap, 3),
                               taujf=round(net_gap, 3), taujj=round(tau_j, 3))
    return ModelParams(micro=base.micro, meso=meso, lift=lift), reasons
