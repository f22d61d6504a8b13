"""A SUMO ``.net.xml`` as LIFT and lwr read it: edges and their lanes (internal ones too),
connections, the junctions' right of way (``<request>`` rows) and the traffic lights'
programs, behind sumolib's method names (``sumolib.net``), which ``network`` and
``priority`` call on either.

Why not ``sumolib.net.readNet``: it turns every element of the net into objects through a
Python SAX handler (shapes, pedestrian structures, every lane's index looked up in a
list), 1.0 s of a 7.5 MB city net that LIFT then simulates for four hours in 3 s.
ElementTree parses in C, and only what the engines read becomes an object (0.4 s). What
it keeps is sumolib's: an edge's speed is its last lane's and its length its first's, the
pedestrian edges and their connections are read (they number the junction's request
rows), a macro connector and its connections are not, a lane's permissions are sumolib's
(``get_allowed``).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from sumolib.net.lane import get_allowed

EDGE_FUNCTIONS = ("", "internal", "crossing", "walkingarea")  # sumolib's, read with internal edges


class Lane:
    __slots__ = ("_edge", "_index", "_speed", "_length", "_allowed", "_outgoing")

    def __init__(self, edge: "Edge", index: int, speed: float, length: float, allowed):
        self._edge, self._index, self._speed, self._length = edge, index, speed, length
        self._allowed, self._outgoing = allowed, []

    def getEdge(self) -> "Edge":
        return self._edge

    def getIndex(self) -> int:
        return self._index

    def getSpeed(self) -> float:
        return self._speed

    def getLength(self) -> float:
        return self._length

    def allows(self, vclass: str) -> bool:
        return vclass in self._allowed

    def getOutgoing(self) -> list:
        return self._outgoing


class Edge:
    __slots__ = ("_id", "_function", "_to", "_lanes", "_outgoing")

    def __init__(self, id_: str, function: str, to_node):
        self._id, self._function, self._to = id_, function, to_node
        self._lanes, self._outgoing = [], {}

    def getID(self) -> str:
        return self._id

    def getFunction(self) -> str:
        return self._function

    def getToNode(self):
        return self._to

    def getLanes(self) -> list:
        return self._lanes

    def getLane(self, index: int) -> Lane:
        return self._lanes[index]

    def getSpeed(self) -> float:
        return self._lanes[-1]._speed

    def getLength(self) -> float:
        return self._lanes[0]._length

    def getOutgoing(self) -> dict:
        """Target edge -> the connections to it, in the net's order."""
        return self._outgoing


class Connection:
    __slots__ = ("_from_lane", "_to_lane", "_direction", "_tls", "_tl_link", "_state", "_via")

    def __init__(self, from_lane: Lane, to_lane: Lane, direction: str, tls: str, tl_link: int, state: str, via: str):
        self._from_lane, self._to_lane, self._direction = from_lane, to_lane, direction
        self._tls, self._tl_link, self._state, self._via = tls, tl_link, state, via

    def getFrom(self) -> Edge:
        return self._from_lane._edge

    def getTo(self) -> Edge:
        return self._to_lane._edge

    def getFromLane(self) -> Lane:
        return self._from_lane

    def getToLane(self) -> Lane:
        return self._to_lane

    def getDirection(self) -> str:
        return self._direction

    def getTLSID(self) -> str:
        return self._tls

    def getTLLinkIndex(self) -> int:
        return self._tl_link

    def getState(self) -> str:
        return self._state

    def getViaLaneID(self) -> str:
        return self._via


class Node:
    """A junction: its incoming lanes in SUMO's order and its ``<request>`` responses
    (index -> response row), under sumolib's attribute names (``priority`` reads them)."""

    __slots__ = ("_id", "_incLanes", "_prohibits", "_incoming")

    def __init__(self, id_: str):
        self._id, self._incLanes, self._prohibits, self._incoming = id_, [], {}, []

    def getID(self) -> str:
        return self._id

    def getIncoming(self) -> list:
        return self._incoming


class Phase:
    __slots__ = ("duration", "state")

    def __init__(self, duration: float, state: str):
        self.duration, self.state = duration, state


class Program:
    __slots__ = ("_offset", "_phases")

    def __init__(self, offset: float, phases: list):
        self._offset, self._phases = offset, phases

    def getOffset(self) -> float:
        return self._offset

    def getPhases(self) -> list:
        return self._phases


class TrafficLight:
    __slots__ = ("_id", "_programs")

    def __init__(self, id_: str):
        self._id, self._programs = id_, {}

    def getID(self) -> str:
        return self._id

    def getPrograms(self) -> dict:
        return self._programs


class Net:
    def __init__(self):
        self._edges: dict[str, Edge] = {}
        self._nodes: dict[str, Node] = {}
        self._lights: dict[str, TrafficLight] = {}

    def getEdges(self, withInternal: bool = True) -> list:  # noqa: N803 (sumolib's name)
        return [e for e in self._edges.values() if withInternal or e._function == ""]

    def getLane(self, id_: str) -> Lane:
        edge, _, index = id_.rpartition("_")
        return self._edges[edge]._lanes[int(index)]

    def getTrafficLights(self) -> list:
        return list(self._lights.values())

    def _node(self, id_: str) -> Node:
        node = self._nodes.get(id_)
        if node is None:
            node = self._nodes[id_] = Node(id_)
        return node

    def _light(self, id_: str) -> TrafficLight:
        light = self._lights.get(id_)
        if light is None:
            light = self._lights[id_] = TrafficLight(id_)
        return light


def read_net(path: Path) -> Net:
    """The net of ``path`` (sumolib's ``readNet(withInternal=True, withPrograms=True)``, for
    what the engines read)."""
    root = ET.parse(path).getroot()
    net = Net()
    permissions: dict = {}
    for element in root:
        tag = element.tag
        if tag == "edge":
            attrs = element.attrib
            function, id_ = attrs.get("function", ""), attrs["id"]
            if function in EDGE_FUNCTIONS:
                # sumolib: an internal edge's node is its junction
                to_id = id_[1:id_.rfind("_")] if function else attrs["to"]
                edge = net._edges[id_] = Edge(id_, function, net._node(to_id))
                edge._to._incoming.append(edge)
                for index, lane in enumerate(element.iter("lane")):
                    la = lane.attrib
                    key = (la.get("allow"), la.get("disallow"))
                    if key not in permissions:
                        permissions[key] = get_allowed(*key)
                    edge._lanes.append(Lane(edge, index, float(la["speed"]), float(la["length"]), permissions[key]))
        elif tag == "junction":
            attrs = element.attrib
            if attrs["id"][0] != ":":
                node = net._node(attrs["id"])
                node._incLanes = attrs["incLanes"].split(" ")
                for request in element.iter("request"):
                    node._prohibits[int(request.get("index"))] = request.get("response")
        elif tag == "connection":
            attrs = element.attrib
            source, target = attrs["from"], attrs["to"]
            if source not in net._edges or target not in net._edges:  # a macro connector's
                continue
            from_lane = net._edges[source]._lanes[int(attrs["fromLane"])]
            to_lane = net._edges[target]._lanes[int(attrs["toLane"])]
            tls = attrs.get("tl", "")
            if tls:
                net._light(tls)
            conn = Connection(from_lane, to_lane, attrs["dir"], tls, int(attrs["linkIndex"]) if tls else -1,
                              attrs["state"], attrs.get("via", ""))
            from_lane._edge._outgoing.setdefault(to_lane._edge, []).append(conn)
            from_lane._outgoing.append(conn)
        elif tag == "tlLogic":
            attrs = element.attrib
            phases = [Phase(float(p.get("duration")), p.get("state")) for p in element.iter("phase")]
            net._light(attrs["id"])._programs[attrs["programID"]] = Program(float(attrs.get("offset", 0)), phases)
    return net
