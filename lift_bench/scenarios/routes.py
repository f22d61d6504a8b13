"""A built route file read back: its explicit vehicles and the mix of their vehicle types.

Every scenario kind ends with ``<name>.rou.xml`` holding one ``<vehicle>`` per departure,
each with a numeric ``depart`` and a route (by reference or inline). ``departures.csv`` is
derived from that file, so the SUMO models and our engines read the same departures.
"""

from __future__ import annotations

import csv
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UserError

DEFAULT_VTYPE = "DEFAULT_VEHTYPE"
# SUMO's default length (m) by vehicle class, for vTypes that give a vClass and no length
# (SUMOVTypeParameter's getDefaultVehicleLength; minGap is 2.5 m for all of these but
# bicycles). Classes not listed (rail, ships, pedestrians) are not road traffic.
VCLASS_LENGTH = {
    "passenger": 5.0, "private": 5.0, "taxi": 5.0, "evehicle": 5.0, "custom1": 5.0, "custom2": 5.0,
    "emergency": 6.5, "authority": 6.5, "army": 6.5, "vip": 5.0, "delivery": 6.5, "truck": 7.1,
    "trailer": 16.5, "bus": 12.0, "coach": 14.0, "motorcycle": 2.2, "moped": 2.1, "bicycle": 1.6,
}
# SUMO's default acceleration and deceleration (m/s^2) by vehicle class, for vTypes that
# give none (the classes not listed: a passenger car's)
VCLASS_KINEMATICS = {"truck": (1.3, 4.0), "trailer": (1.1, 4.0), "bus": (1.2, 4.0), "coach": (2.0, 4.0),
                     "motorcycle": (6.0, 10.0), "moped": (1.1, 7.0), "bicycle": (1.2, 3.0),
                     "delivery": (2.6, 4.5), "emergency": (2.6, 4.5)}
PASSENGER_KINEMATICS = (2.6, 4.5)
SPREAD_WARNING = 0.10  # warn when vehicle types' length + minGap differ by more than 10 %


@dataclass(frozen=True)
class RouteVehicle:
    id: str
    depart: float
    type: str
    edges: tuple[str, ...]
    route: str  # the group travel times are reported for (see ``write_departures``)
    depart_lane: str
    features: tuple[str, ...] = ()  # what SUMO drives of it that LIFT, lwr and uxsim do not (``FEATURES``)
    depart_speed: str = ""  # as given ("": SUMO's default, the lane's average speed)
    speed_factor: float = 1.0  # its desired speed over the limit: its own speedFactor, else its vType's mean


# What a vehicle may ask of SUMO that LIFT, lwr and uxsim do not do, in words for the run's
# notes: an attribute given with a value other than those their rules already match (they
# insert at the first edge's upstream end, at free speed, on pooled lanes, and leave at the
# last edge's end), stops, and a rerouting device.
FEATURES = {
    "stops": "stop on the way (<stop>): lift, lwr and uxsim drive through",
    "departLane": "depart on a given lane: lift, lwr and uxsim pool an edge's lanes",
    "departPos": "depart mid-edge (departPos): lift, lwr and uxsim insert at the edge's upstream end",
    "departSpeed": "depart at a given speed: lift, lwr and uxsim insert at free speed",
    "arrivalLane": "arrive on a given lane: lift, lwr and uxsim pool an edge's lanes",
    "arrivalPos": "arrive before the edge's end (arrivalPos): lift, lwr and uxsim leave at its end",
    "arrivalSpeed": "arrive at a given speed: lift, lwr and uxsim keep theirs",
    "via": "give via edges: every model drives the route duarouter made through them",
    "rerouting": "carry a rerouting device: SUMO may change their routes, lift, lwr and uxsim drive the given ones",
    "speedFactor": "drive at a desired speed of their own (a speedFactor, drawn for each from its vType's spread, "
                   "SUMO's default speedDev 0.1 where it sets none, and written into the scenario): micro, meso and "
                   "meso-ltm drive it, slow drivers leading platoons; lwr and uxsim drive every vehicle at the speed "
                   "limit (lift too with speed_factors off)",
    "speedDistribution": "draw a desired speed from their vType's distribution, not a normal, which SUMO draws "
                         "itself: micro, meso and meso-ltm drive it; lift, lwr and uxsim drive them at the speed limit",
}
_MATCHED = {  # the values of each attribute that the engines' rules already match
    "departLane": {"", "best", "first", "free", "allowed", "random"},
    "departPos": {"", "base", "0", "0.0", "0.00"},
    "departSpeed": {"", "max", "desired", "speedLimit", "avg"},
    "arrivalLane": {"", "current"},
    "arrivalPos": {"", "max"},
    "arrivalSpeed": {"", "current"},
}


def _features(el, route_stops: bool, vtype_reroutes: bool, spread: str | None) -> tuple[str, ...]:
    found = [name for name, matched in _MATCHED.items() if el.get(name, "") not in matched]
    if spread:
        found.append(spread)
    if el.find("stop") is not None or route_stops:
        found.append("stops")
    if el.get("via"):
        found.append("via")
    if vtype_reroutes or _reroutes(el):
        found.append("rerouting")
    return tuple(sorted(found))


DEFAULT_SPEED_FACTOR = (1.0, 0.1, 0.2, 2.0)  # SUMO's for cars: normc(1, 0.1, 0.2, 2)


def speed_factor(vtype) -> tuple[float, float, float, float]:
    """A vType's speed factor as SUMO draws it, normc(mean, dev, min, max) (None: SUMO's default
    type): its norm/normc speedFactor, else a plain speedFactor (1 if none) spread by its
    speedDev, SUMO's default 0.1 for cars where none is given, within [0.2, 2]; a
    distribution of another kind, SUMO's default spread (the notes count it; the scenario
    leaves its vehicles to SUMO's own draws)."""
    parsed = _parse_speed_factor(vtype)
    return DEFAULT_SPEED_FACTOR if parsed is None else parsed


def _parse_speed_factor(vtype) -> tuple[float, float, float, float] | None:
    """``speed_factor``'s normc, or None for a distribution of another kind, which the
    scenario leaves to SUMO's own draws."""
    if vtype is None:
        return DEFAULT_SPEED_FACTOR
    factor = vtype.get("speedFactor", "").strip()
    try:
        if factor.startswith("norm"):
            parts = [float(x) for x in factor[factor.find("(") + 1:factor.rfind(")")].split(",")]
            mean, dev = parts[0], parts[1] if len(parts) > 1 else 0.0
            lo, hi = (parts[2], parts[3]) if len(parts) > 3 else (0.2, 2.0)
            return mean, dev, lo, hi
        return float(factor or 1.0), float(vtype.get("speedDev", "0.1")), 0.2, 2.0
    except ValueError:
        return None


def draw_speed_factor(rng: np.random.Generator, mean: float, dev: float, lo: float, hi: float) -> float:
    """One draw of normc(mean, dev, lo, hi): a normal redrawn until it falls within the
    bounds, clipped after 100 tries."""
    f = mean
    for _ in range(100):
        f = rng.normal(mean, dev)
        if lo <= f <= hi:
            break
    return min(max(f, lo), hi)


def write_speed_factors(root: ET.Element, seed: int) -> None:
    """Give each vehicle of a route file's tree (``root``, its vTypes first), in file order,
    a speedFactor drawn (seeded) from its vType's spread, as SUMO would draw one at its
    insertion: written into the scenario, every model that drives desired speeds drives
    the same ones (SUMO's own draws are its RNG's, which no other model can repeat). A
    vehicle with a speedFactor of its own, or of a type without a spread, keeps its file's,
    and so does one of a type whose distribution is not a normal."""
    rng = np.random.default_rng(seed)
    factors = {DEFAULT_VTYPE: speed_factor(None)}
    for el in root:
        if el.tag == "vType":
            factors[el.get("id")] = _parse_speed_factor(el)  # None: SUMO draws it
        elif el.tag == "vehicle" and el.get("speedFactor") is None:
            mean, dev, lo, hi = factors.get(el.get("type", DEFAULT_VTYPE)) or (1.0, 0.0, 1.0, 1.0)
            if dev > 0:
                el.set("speedFactor", f"{draw_speed_factor(rng, mean, dev, lo, hi):.4f}")


def _reroutes(el) -> bool:
    """A rerouting device asked for by a vehicle's or a vType's own parameters."""
    return any(p.get("key") in ("has.rerouting.device", "device.rerouting.probability")
               and p.get("value", "").lower() not in ("false", "0", "0.0") for p in el.findall("param"))


def feature_notes(counts: dict[str, int]) -> list[str]:
    """One note per feature the vehicles use (``counts``: feature -> vehicles)."""
    return [f"{n} vehicle(s) {FEATURES[f]}" for f, n in sorted(counts.items()) if n]


@dataclass(frozen=True)
class RouteGroups:
    """What the user's route files said about a vehicle's group, which an expanded route
    file no longer says: the flow it came from (SUMO names a flow's vehicles
    ``<flow>.<n>``) or the named route (or route distribution) it referenced."""

    flows: frozenset[str] = frozenset()
    named: dict[str, str] = field(default_factory=dict)  # vehicle id -> route id

    def of(self, vehicle_id: str) -> str | None:
        flow = vehicle_id.rpartition(".")[0]
        return self.named.get(vehicle_id) or (flow if flow in self.flows else None)


@dataclass(frozen=True)
class VehicleType:
    id: str
    length: float
    min_gap: float
    vehicles: int
    accel: float = PASSENGER_KINEMATICS[0]
    decel: float = PASSENGER_KINEMATICS[1]

    @property
    def effective_length(self) -> float:
        return self.length + self.min_gap


@dataclass(frozen=True)
class VehicleMix:
    """The vehicle types the departures use. LIFT and lwr need one vehicle: the
    demand-weighted mean of length + minGap (and of length, for occupancy)."""

    types: tuple[VehicleType, ...]

    @property
    def vehicles(self) -> int:
        return sum(t.vehicles for t in self.types)

    def _mean(self, value) -> float:
        return sum(value(t) * t.vehicles for t in self.types) / self.vehicles

    @property
    def effective_length(self) -> float:
        return self._mean(lambda t: t.effective_length)

    @property
    def length(self) -> float:
        return self._mean(lambda t: t.length)

    @property
    def accel(self) -> float:
        return self._mean(lambda t: t.accel)

    @property
    def decel(self) -> float:
        return self._mean(lambda t: t.decel)

    @property
    def spread(self) -> float:
        """(largest - smallest length + minGap) / the demand-weighted mean."""
        sizes = [t.effective_length for t in self.types]
        return (max(sizes) - min(sizes)) / self.effective_length

    def note(self) -> str | None:
        if len(self.types) < 2:
            return None
        used = ", ".join(f"{t.id} {t.effective_length:g} m x {t.vehicles}" for t in self.types)
        text = (f"{len(self.types)} vehicle types (length + minGap: {used}): micro, meso and meso-ltm use "
                f"each as given; lift and lwr use their demand-weighted mean, {self.effective_length:.3f} m")
        if self.spread > SPREAD_WARNING:
            text += f" (warning: the types differ by {self.spread:.0%}, more than {SPREAD_WARNING:.0%})"
        return text


def _float(element, key: str, default: float | None, source: str) -> float:
    value = element.get(key)
    if value is None:
        if default is None:
            raise UserError(f"{source}: {element.tag} {element.get('id')!r}: {key} is required")
        return default
    try:
        return float(value)
    except ValueError:
        raise UserError(f"{source}: {element.tag} {element.get('id')!r}: {key}={value!r} is not a number") from None


def _vtype(element, source: str) -> tuple:
    """(length, minGap, accel, decel, speed factor, whether the scenario draws it) of a vType,
    SUMO's defaults for its vClass where it gives none."""
    vclass = element.get("vClass", "passenger")
    default_length = VCLASS_LENGTH.get(vclass)
    if default_length is None and element.get("length") is None:
        raise UserError(f"{source}: vType {element.get('id')!r}: vClass {vclass!r} is not road traffic "
                        "(give length and minGap to use it)")
    default_gap = 0.5 if vclass == "bicycle" else 2.5
    accel, decel = VCLASS_KINEMATICS.get(vclass, PASSENGER_KINEMATICS)
    parsed = _parse_speed_factor(element)
    return (_float(element, "length", default_length, source), _float(element, "minGap", default_gap, source),
            _float(element, "accel", accel, source), _float(element, "decel", decel, source),
            DEFAULT_SPEED_FACTOR if parsed is None else parsed, parsed is not None)


def _desired_speed(el, vtype: tuple, source: str) -> tuple[float, str | None]:
    """A vehicle's speed factor as lift reads it, and what its desired speed is among
    ``FEATURES`` (None: the speed limit): its own speedFactor; else its type's mean, where
    the scenario draws the type's spread; else 1, for a type whose distribution SUMO draws
    itself."""
    (mean, dev, _, _), drawn = vtype[4], vtype[5]
    if el.get("speedFactor") is not None:
        factor = _float(el, "speedFactor", None, source)
        if not (factor > 0 and math.isfinite(factor)):
            raise UserError(f"{source}: vehicle {el.get('id')!r}: speedFactor={factor:g} must be a positive number")
        return factor, "speedFactor" if factor != 1.0 else None
    if not drawn:
        return 1.0, "speedDistribution"
    return mean, "speedFactor" if dev > 0 or mean != 1.0 else None


def read_vehicles(routes: Path, groups: RouteGroups = RouteGroups()) -> tuple[list[RouteVehicle], dict]:
    """The vehicles of a built route file in file order, and its vTypes (id -> (length,
    minGap, accel, decel, speed factor, drawn by the scenario)). A vehicle's ``route`` group is its group in ``groups``, else its named route,
    else ``first>last`` edge."""
    source = routes.name
    named, vtypes, vehicles = {}, {DEFAULT_VTYPE: (5.0, 2.5, *PASSENGER_KINEMATICS, speed_factor(None), True)}, []
    stops, reroute = set(), set()  # named routes with stops, vTypes with a rerouting device
    for _, el in ET.iterparse(routes, events=("end",)):
        if el.tag == "vType":
            vtypes[el.get("id")] = _vtype(el, source)
            if _reroutes(el):
                reroute.add(el.get("id"))
        elif el.tag == "route" and el.get("id"):
            named[el.get("id")] = tuple(el.get("edges", "").split())
            if el.find("stop") is not None:
                stops.add(el.get("id"))
        elif el.tag == "vehicle":
            vid = el.get("id")
            inline = el.find("route")
            if inline is not None:
                edges = tuple(inline.get("edges", "").split())
            elif el.get("route") in named:
                edges = named[el.get("route")]
            else:
                raise UserError(f"{source}: vehicle {vid!r}: route {el.get('route')!r} is not defined")
            if not edges:
                raise UserError(f"{source}: vehicle {vid!r}: empty route")
            vtype = el.get("type", DEFAULT_VTYPE)
            if vtype not in vtypes:
                raise UserError(f"{source}: vehicle {vid!r}: vType {vtype!r} is not defined")
            route = groups.of(vid) or el.get("route") or f"{edges[0]}>{edges[-1]}"
            route_stops = (inline is not None and inline.find("stop") is not None) or el.get("route") in stops
            factor, spread = _desired_speed(el, vtypes[vtype], source)
            vehicles.append(RouteVehicle(vid, _float(el, "depart", None, source), vtype, edges, route,
                                         el.get("departLane", ""), _features(el, route_stops, vtype in reroute, spread),
                                         el.get("departSpeed", ""), factor))
            el.clear()
    return vehicles, vtypes


def check_depart_lanes(vehicles: list[RouteVehicle], net, source: str) -> None:
    """Refuse a vehicle whose departLane is a lane its first edge does not have (SUMO
    would stop every model's run on it, after the checks)."""
    for v in vehicles:
        if v.depart_lane.isdigit():
            lanes = net.getEdge(v.edges[0]).getLaneNumber() if net.hasEdge(v.edges[0]) else None
            if lanes is not None and int(v.depart_lane) >= lanes:
                raise UserError(f"{source}: vehicle {v.id!r}: departLane={v.depart_lane}: its first edge "
                                f"{v.edges[0]} has {lanes} lane(s) (0..{lanes - 1})")


def feature_counts(vehicles: list[RouteVehicle]) -> dict[str, int]:
    """Per feature (``FEATURES``), the vehicles that use it."""
    counts: dict[str, int] = {}
    for v in vehicles:
        for f in v.features:
            counts[f] = counts.get(f, 0) + 1
    return dict(sorted(counts.items()))


def vehicle_mix(routes: Path) -> VehicleMix:
    """The vehicle types of a built route file (it has at least one vehicle)."""
    return mix_of(*read_vehicles(routes))


def mix_of(vehicles: list[RouteVehicle], vtypes: dict) -> VehicleMix:
    counts: dict[str, int] = {}
    for v in vehicles:
        counts[v.type] = counts.get(v.type, 0) + 1
    return VehicleMix(tuple(VehicleType(t, vtypes[t][0], vtypes[t][1], n, vtypes[t][2], vtypes[t][3])
                            for t, n in sorted(counts.items())))


def write_departures(vehicles: list[RouteVehicle], path: Path) -> None:
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(["id", "route", "depart", "depart_lane", "depart_speed", "speed_factor", "type", "edges"])
        for v in vehicles:
            writer.writerow([v.id, v.route, f"{v.depart:.2f}", v.depart_lane, v.depart_speed, f"{v.speed_factor:g}",
                             v.type, " ".join(v.edges)])
