"""UXsim (toruseo/UXsim) as a peer model: Newell's simplified car-following on links, on
the built network and the departures every other model drives. An optional extra
(``pip install -e ".[peers]"``); UXsim is imported only inside the functions that run it.

Network (``plan``): one UXsim node per SUMO junction and one UXsim link per road edge, with
its car lanes and speed. UXsim has no internal lanes: the internal lane that leads into an
edge (that of its straight predecessor, else its longest) is extra length at the start of
the edge's link, so it is travelled and stores vehicles as in SUMO, and the edge's measures
count only the part behind it. UXsim's node model (no conflicts between movements, merges
shared by ``merge_priority``, here the lanes) stands in for SUMO's junctions.

Fundamental diagram, from the preset's ``lift`` section (as the lwr model's): jam density
per lane 1 / l_eff; UXsim's reaction time is tau_j, from which it derives its wave speed
w = 1 / (reaction time x jam density per lane) = l_eff / tau_j and its time step (reaction
time x deltan, with deltan = 1: no platoons); its capacity is then the triangular
diagram's, u w k_j / (u + w) = lanes / (l_eff / u + tau_j). Where LIFT's tau_f is longer,
each link's outflow is capped at lanes / tau_f (``capacity_out``).

Signals: a signalized junction's node carries its fixed-time ``tlLogic`` (phases, offset:
UXsim and SUMO both put the cycle at (t - offset) mod cycle), and each incoming link the
phases in which its movements are green (yellow too with ``yellow_is_green``). UXsim
signals a whole link, so where a plan gives two movements of one edge different greens,
the link runs its main movement's (the one most routes take, else the straight one), and
the run's notes say so. A link shorter than one step at free speed would lose capacity
(a UXsim vehicle spends at least one step on a link): its lead-in is lengthened to one
step, also noted. Networks are LIFT's links (``lift.network``: a merged chain is one
link, split back onto its edges in the measures). UXsim's phase i lasts its duration plus one time step (``Node.signal_control``
switches once the elapsed time exceeds it), so each phase is given one step shorter.

Demand: one vehicle per departure, its route enforced, so UXsim does no route choice. A
trip ends when the vehicle reaches its destination node, so a route that passes its last
junction before its last edge (a dead end's turnaround, common in random trips) is given a
junction it passes once as its destination, which a node event turns into its own when it
gets there (``uxsim_network.interim_destinations``); the C++ core has no node events, so
there such trips end early, and the run says how many.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import UserError
from ..presets import ModelParams
from ..scenarios import BuiltScenario
from . import BASE_PERIOD, EDGEDATA, EDGEDATA_XML, MODELS, PEER_EXTRA, STAYS, TRIPINFO, point_note
from .lift.output import link_rows, per_edge, write_edgedata
from .lift.unmodelled import short_edge_facts, short_edge_notes
from . import lift_model
from .lift_model import network_of, read_departures, vehicle_notes
from .tripinfo import write_tripinfo
from .uxsim_measures import Logs, edge_sums, trips, write_stays
from .uxsim_network import Plan, interim_destinations, plan
from .uxsim_network import notes as uxsim_notes


def _uxsim():
    if "uxsim" not in MODELS:  # the installed models
        raise UserError(f"UXsim is not installed; install the peer models with: {PEER_EXTRA}")
    import uxsim

    return uxsim


def check(built: BuiltScenario, params: ModelParams) -> None:
    """UXsim installed, and routes it can drive: the plan is LIFT's links, so LIFT's check
    (``lift_model.check``; a route over a bike-only edge is refused in one line, not a
    KeyError in the plan)."""
    _uxsim()
    lift_model.check(built, params)


def describe(built: BuiltScenario, params: ModelParams) -> tuple[list[str], dict]:
    """What the UXsim plan of this network approximates (``uxsim_network.notes``), and how
    it reads the short edges (LIFT's links)."""
    network, layout, departures = _planned(built, params)
    interim = interim_destinations(layout, departures)
    cpp = params.uxsim.core == "cpp"
    facts = {**short_edge_facts(network), "main_movement_signals": dict(layout.main),
             "lengthened_to_one_step": list(layout.lengthened),
             "trips_ending_early": sorted(departures[i].id for i, k in interim.items() if k < 0 or cpp)}
    return (vehicle_notes(built) + short_edge_notes(network) + uxsim_notes(layout, network, interim, cpp)
            + [point_note("uxsim")]), facts


def _planned(built: BuiltScenario, params: ModelParams):
    """(the network as LIFT reads it, its UXsim plan, the departures on its links)."""
    p = params.lift
    network = network_of(built, p, drivers=False)
    departures = read_departures(built.departures, network)
    return network, plan(built.net, network, p.yellow_is_green, p.tau_j, [d.route for d in departures]), departures


def build_world(built: BuiltScenario, params: ModelParams, horizon: float):
    """(the UXsim World without vehicles, the network, the plan, the departures)."""
    uxsim = _uxsim()
    p, mix = params.lift, built.vehicle_mix
    network, layout, departures = _planned(built, params)
    world = uxsim.World(name="", deltan=1, reaction_time=p.tau_j, tmax=horizon, random_seed=built.seed,
                        print_mode=0, save_mode=0, show_mode=0, show_progress=0,
                        cpp=params.uxsim.core == "cpp")
    step = p.tau_j
    for name, (x, y, phases, offset) in layout.nodes.items():
        if phases:
            world.addNode(name, x, y, signal=[max(d - step, 0.0) for d in phases], signal_offset=offset)
        else:
            world.addNode(name, x, y)
    for lid, link in layout.links.items():
        spec = network.links[lid]
        own_headway = mix.effective_length / spec.speed + p.tau_j  # per lane, at UXsim's own capacity
        # a link whose movements no signal controls goes in every phase of its node
        group = link.signal_group or tuple(range(len(layout.nodes[link.end][2]))) or (0,)
        world.addLink(lid, link.start, link.end, length=spec.length + link.lead_in, free_flow_speed=spec.speed,
                      jam_density_per_lane=1.0 / mix.effective_length, number_of_lanes=spec.lanes,
                      merge_priority=spec.lanes, signal_group=list(group),
                      capacity_out=spec.lanes / p.tau_f if p.tau_f > own_headway else None)
    return world, network, layout, departures


def simulate(built: BuiltScenario, params: ModelParams, horizon: float, progress=None):
    """Run UXsim to the horizon, a base period at a time; (world, network, plan, departures,
    Logs). A departure joins the World only in the period it departs in, and the Python
    core's logs are taken out of its vehicles after every period (on the 3-hour corridor the
    outputs are byte-identical to a World given every vehicle up front): UXsim logs every vehicle
    it holds at every step, from its creation on, in seven Python lists (5.6 GB on the
    10x10 grid with its 12,000 vehicles added up front). The C++ core keeps its logs
    compactly and is read at the end."""
    world, network, layout, departures = build_world(built, params, horizon)
    cpp = params.uxsim.core == "cpp"
    if cpp:  # the C++ core would turn every vehicle's log into Python arrays at the end (4 GB on the grid)
        world._skip_log_on_terminate = True  # as UXsim's own DTA solvers do
    recorder = _Recorder(layout, len(departures))
    interim = {} if cpp else interim_destinations(layout, departures)
    due = iter(sorted((d.depart, i) for i, d in enumerate(departures) if d.depart < horizon))
    upcoming = next(due, None)
    t = 0.0
    while t < horizon:
        t = min(t + BASE_PERIOD, horizon)
        # every vehicle due by the period's last step: ``exec_simulation(until_t=t)`` also
        # runs the step at t, and a vehicle added after its departure step would start late
        while upcoming is not None and upcoming[0] < t + params.lift.tau_j:
            dep = departures[upcoming[1]]
            final = layout.links[dep.route[-1]].end
            k = interim.get(upcoming[1], -1)
            stand_in = layout.links[dep.route[k]].end if k >= 0 else final
            vehicle = world.addVehicle(layout.links[dep.route[0]].start, stand_in, dep.depart, name=dep.id)
            vehicle.enforce_route(list(dep.route))
            if stand_in != final:  # reaching it on link k, the trip's destination becomes its own
                vehicle.node_event[world.get_node(stand_in)] = _destination_switch(vehicle, world.get_node(final))
            recorder.watch(upcoming[1], vehicle)
            upcoming = next(due, None)
        world.exec_simulation(until_t=t)
        if not cpp:
            recorder.harvest()
        if progress is not None:
            progress(t)
    if cpp:
        recorder.read_cpp(world)
    else:
        recorder.harvest(final=True)
    return world, network, layout, departures, recorder.logs()


def _destination_switch(vehicle, final):
    """A node event: from now on the vehicle's destination is ``final``."""
    def switch():
        vehicle.dest = final
    return switch


def run(built: BuiltScenario, params: ModelParams, horizon: float, out: Path, progress, xml: bool = False) -> None:
    out.mkdir(parents=True, exist_ok=True)
    _, network, layout, departures, logs = simulate(built, params, horizon, progress)
    tables, per_vehicle = edge_sums(logs, network, layout, params.lift.tau_j, horizon, BASE_PERIOD)
    write_edgedata(out / EDGEDATA, *per_edge(link_rows(tables, network), network), horizon, BASE_PERIOD,
                   built.vehicle_mix.length, "uxsim", out / EDGEDATA_XML if xml else None)
    write_stays(out / STAYS, logs, departures, horizon, network, layout)
    write_tripinfo(out / TRIPINFO, trips(logs, departures, network, per_vehicle), horizon)


class _Recorder:
    """Takes the logs out of the vehicles UXsim holds: from the Python core's vehicles after
    every period (emptying them), from the C++ core's flat arrays at the end."""

    LOGS = ("log_t", "log_state", "log_link", "log_x", "log_s", "log_v", "log_lane")

    def __init__(self, layout: Plan, vehicles: int):
        self.index = {lid: k for k, lid in enumerate(layout.links)}
        self.stays: list = [[] for _ in range(vehicles)]
        self.arrived: list = [None] * vehicles
        self.active: dict = {}  # departure index -> UXsim vehicle, until its trip is over
        self.created: list = []  # departure index of each vehicle, in the order UXsim got them
        self.rows: list = []

    def watch(self, i: int, vehicle) -> None:
        self.active[i] = vehicle
        self.created.append(i)

    def harvest(self, final: bool = False) -> None:
        index = self.index
        for i, veh in list(self.active.items()):
            links = np.array([index[link.name] if link != -1 else -1 for link in veh.log_link], dtype=np.int64)
            on = links >= 0
            if on.any():
                self.rows.append((np.full(on.sum(), i), np.asarray(veh.log_t, float)[on], links[on],
                                  np.asarray(veh.log_x, float)[on], np.asarray(veh.log_v, float)[on]))
            for name in self.LOGS:
                getattr(veh, name).clear()
            if final or veh.state in ("end", "abort"):
                self._trip(i, [(float(t), link if isinstance(link, str) else link.name) for t, link in veh.log_t_link])
                del self.active[i]

    def read_cpp(self, world) -> None:
        """The C++ core's logs, all vehicles at once (its compact arrays: no steps at home;
        log_t_link ids -1 home, -2 end, else a link)."""
        flat = world._cpp_world.build_all_vehicle_logs_flat_compact()
        names = [link.name for link in world.LINKS]
        remap = np.array([self.index[n] for n in names])  # UXsim's link index -> the plan's
        link = np.asarray(flat["log_link"], dtype=np.int64)
        on = link >= 0  # -1: not on a link
        vehicle = np.repeat(np.array(self.created, dtype=np.int64), np.diff(flat["offsets"]))
        self.rows.append((vehicle[on], np.asarray(flat["log_t"], float)[on], remap[link[on]],
                          np.asarray(flat["log_x"], float)[on], np.asarray(flat["log_v"], float)[on]))
        ids, times, bounds = flat["ltl_id"].tolist(), flat["ltl_t"].tolist(), flat["ltl_offsets"].tolist()
        for k, i in enumerate(self.created):
            a, b = bounds[k], bounds[k + 1]
            self._trip(i, [(t, "home" if j == -1 else "end" if j == -2 else names[j])
                           for t, j in zip(times[a:b], ids[a:b])])

    def _trip(self, i: int, route: list) -> None:
        """Departure ``i``'s stays and arrival from its (time, link name | home | end) list."""
        for (t, link), nxt in zip(route, route[1:] + [None]):
            if link == "end":
                self.arrived[i] = t
            elif link != "home":
                self.stays[i].append((link, t, nxt[0] if nxt is not None else None))

    def logs(self) -> Logs:
        columns = [np.concatenate([r[c] for r in self.rows]) if self.rows else np.empty(0) for c in range(5)]
        vehicle, t, link = columns[0].astype(np.int64), columns[1], columns[2].astype(np.int64)
        order = np.lexsort((t, vehicle))  # a vehicle's rows, in time order, one after another
        return Logs(self.stays, self.arrived, vehicle[order], t[order], link[order], columns[3][order],
                    columns[4][order])
