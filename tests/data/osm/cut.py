"""Cut a bounding box out of an OpenStreetMap XML file: the nodes inside it, of each road
cars may use its longest run of consecutive nodes inside it, and the turn restrictions
whose members all survive. How ``monaco-centre.osm`` was made (see README.md beside it):

    python cut.py network.osm monaco-centre.osm 43.733 7.412 43.745 7.430

The MoST scenario's extract writes tunnels and bridges as ``highway=<type>_tunnel`` and
``<type>_bridge`` (for its own netconvert type map); the cut writes them back as OSM has
them, ``highway=<type>`` with ``tunnel=yes`` or ``bridge=yes``, so that netconvert's
default types read them.
"""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET


CAR_ROADS = {"motorway", "motorway_link", "trunk", "trunk_link", "primary", "primary_link", "secondary",
             "secondary_link", "tertiary", "tertiary_link", "unclassified", "residential", "living_street",
             "service", "road"}


def cut(source: str, target: str, south: float, west: float, north: float, east: float) -> None:
    root = ET.parse(source).getroot()
    inside = {n.get("id") for n in root.iter("node")
              if south <= float(n.get("lat")) <= north and west <= float(n.get("lon")) <= east}
    out = ET.Element("osm", version="0.6", generator="liftbench tests/data/osm/cut.py")
    ET.SubElement(out, "bounds", minlat=str(south), minlon=str(west), maxlat=str(north), maxlon=str(east))
    ways, used = [], set()
    for way in root.iter("way"):
        tags = {t.get("k"): t.get("v") for t in way.iter("tag")}
        if tags.get("highway", "").split("_")[0] not in CAR_ROADS:
            continue
        refs = [nd.get("ref") for nd in way.iter("nd")]
        best, run = [], []
        for ref in refs:
            run = run + [ref] if ref in inside else []
            if len(run) > len(best):
                best = run
        if len(best) >= 2:
            ways.append((way, best))
            used.update(best)
    for node in root.iter("node"):
        if node.get("id") in used:
            out.append(node)
    kept = set()
    for way, best in ways:
        element = ET.SubElement(out, "way", {k: v for k, v in way.attrib.items()})
        for ref in best:
            ET.SubElement(element, "nd", ref=ref)
        for tag in way.iter("tag"):
            key, value = tag.get("k"), tag.get("v")
            if key == "highway" and value.endswith(("_tunnel", "_bridge")):
                value, structure = value.rsplit("_", 1)
                ET.SubElement(element, "tag", k=structure, v="yes")
            ET.SubElement(element, "tag", k=key, v=value)
        kept.add(way.get("id"))
    for relation in root.iter("relation"):
        tags = {t.get("k"): t.get("v") for t in relation.iter("tag")}
        members = list(relation.iter("member"))
        if tags.get("type") == "restriction" and all(
                (m.get("ref") in kept) if m.get("type") == "way" else (m.get("ref") in used) for m in members):
            out.append(relation)
    ET.indent(out, space=" ")
    ET.ElementTree(out).write(target, encoding="UTF-8", xml_declaration=True)


if __name__ == "__main__":
    cut(sys.argv[1], sys.argv[2], *map(float, sys.argv[3:7]))
