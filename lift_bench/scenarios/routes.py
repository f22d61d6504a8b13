"""A built route file read back: its explicit vehicles and the mix of their vehicle types.

Every scenario kind ends with ``<name>.rou.xml`` holding one ``<vehicle>`` per departure,
each with a numeric ``depart`` and a route (by reference or inline). ``departures.csv`` is
derived from that file, so the SUMO models and our engines read the same departures.
"""

from __future__ import annotations

import csv
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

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
SPREAD_WARNING = 0.10  # warn when vehicle types' length + minGap differ by more than 10 %


@dataclass(frozen=True)
class RouteVehicle:
    id: str
    depart: float
    type: str
    edges: tuple[str, ...]
    route: str  # the group travel times are reported for (see ``write_departures``)
    depart_lane: str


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


def _vtype(element, source: str) -> tuple[float, float]:
    vclass = element.get("vClass", "passenger")
    default_length = VCLASS_LENGTH.get(vclass)
    if default_length is None and element.get("length") is None:
        raise UserError(f"{source}: vType {element.get('id')!r}: vClass {vclass!r} is not road traffic "
                        "(give length and minGap to use it)")
    default_gap = 0.5 if vclass == "bicycle" else 2.5
    return _float(element, "length", default_length, source), _float(element, "minGap", default_gap, source)


def read_vehicles(routes: Path, groups: RouteGroups = RouteGroups()) -> tuple[list[RouteVehicle], dict]:
    """The vehicles of a built route file in file order, and its vTypes (id -> (length,
    minGap)). A vehicle's ``route`` group is its group in ``groups``, else its named route,
    else ``first>last`` edge."""
    source = routes.name
    named, vtypes, vehicles = {}, {DEFAULT_VTYPE: (5.0, 2.5)}, []
    for _, el in ET.iterparse(routes, events=("end",)):
        if el.tag == "vType":
            vtypes[el.get("id")] = _vtype(el, source)
        elif el.tag == "route" and el.get("id"):
            named[el.get("id")] = tuple(el.get("edges", "").split())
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
            vehicles.append(RouteVehicle(vid, _float(el, "depart", None, source), vtype, edges, route,
                                         el.get("departLane", "")))
            el.clear()
    return vehicles, vtypes


def vehicle_mix(routes: Path) -> VehicleMix:
    """The vehicle types of a built route file (it has at least one vehicle)."""
    return mix_of(*read_vehicles(routes))


def mix_of(vehicles: list[RouteVehicle], vtypes: dict) -> VehicleMix:
    counts: dict[str, int] = {}
    for v in vehicles:
        counts[v.type] = counts.get(v.type, 0) + 1
    return VehicleMix(tuple(VehicleType(t, *vtypes[t], n) for t, n in sorted(counts.items())))


def write_departures(vehicles: list[RouteVehicle], path: Path) -> None:
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(["id", "route", "depart", "depart_lane", "type", "edges"])
        for v in vehicles:
            writer.writerow([v.id, v.route, f"{v.depart:.2f}", v.depart_lane, v.type, " ".join(v.edges)])
