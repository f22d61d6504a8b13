"""edgeData files: SUMO's ``meandata`` as Parquet (the store) or XML (on request), read and
written with one column set.

SUMO 1.28 writes Parquet itself when an ``edgeData`` file ends in ``.parquet``: one row per
(interval, edge), the XML's attributes as columns named ``<element>_<attribute>``
(``interval_begin``, ``edge_id``, ``edge_sampledSeconds``, ...; times as text, measures as
float32, counts as int32, NaN where the XML leaves an attribute out), uncompressed.
``compact`` rewrites it with the columns of ``KEPT`` (times as float64, edge ids
dictionary-encoded, zstd): a third of its size. LIFT, lwr and uxsim write those columns
through pyarrow (float64: lwr's counts are fractions), so a reader needs nothing but the
column names. ``read`` returns the quantities the edge table is built from; ``counts`` the
in- and outflows the N-curves sum.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd

COLUMNS = ["edge", "begin", "end", "sampled_seconds", "distance", "entered", "left"]
COUNTS = ["departed", "arrived", "entered", "left"]
# SUMO's measures, as its XML carries them (``run --xml``)
MEASURES = ["sampledSeconds", "traveltime", "density", "laneDensity", "occupancy", "waitingTime", "timeLoss",
            "speed", "speedRelative"]
# what a model folder's Parquet keeps: what the edge table and the N-curves are built from
# (density, flow and speed follow from these and the edge's length; SUMO's other measures,
# waiting time, time loss, lane changes, ..., are in its XML with ``run --xml``)
KEPT = ["sampledSeconds", "speed", *COUNTS]
TIMES = ["interval_begin", "interval_end", "interval_id", "edge_id"]


def read(path: Path) -> pd.DataFrame:
    """Raw edgeData intervals: edge, begin, end, sampled_seconds, distance, entered, left.

    SUMO reports ``speed`` as distance / sampledSeconds, so distance = speed *
    sampledSeconds, in both formats, as the edge table has always been built (SUMO's own
    ``distance`` column, which the XML does not carry, is 3.4 % below it in micro on the
    corridor, and SUMO does not document which of the two Edie's flow should take). Edges
    absent from an interval had no vehicle. Counts are read as numbers, not integers: the
    fluid lwr model passes fractions of vehicles."""
    df = _rows(path, ["sampledSeconds", "speed", "entered", "left"])
    df = df.rename(columns={"sampledSeconds": "sampled_seconds"})
    df["distance"] = df["speed"] * df["sampled_seconds"]
    return df[COLUMNS]


def counts(path: Path, edges) -> pd.DataFrame:
    """edge, begin, end and the four counts of ``edges`` in every interval an edge appears
    in (XML may leave an empty edge out)."""
    return _rows(path, COUNTS, set(edges))


def _rows(path: Path, attributes: list[str], edges: set | None = None) -> pd.DataFrame:
    """edge, begin, end and ``attributes`` (numbers, 0 where SUMO leaves one out) of every
    edge (of ``edges``) in every interval, from Parquet or XML."""
    columns = ["edge", "begin", "end", *attributes]
    if Path(path).suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.compute as pc
        import pyarrow.parquet as pq

        table = pq.read_table(path, columns=["edge_id", "interval_begin", "interval_end",
                                             *(f"edge_{a}" for a in attributes)])
        if edges is not None:
            table = table.filter(pc.is_in(table["edge_id"].cast(pa.string()),
                                          value_set=pa.array(sorted(edges), type=pa.string())))
        df = table.to_pandas()
        df.columns = columns
        for c in columns[1:]:
            df[c] = pd.to_numeric(df[c]).astype(float).fillna(0.0)
        df["edge"] = df["edge"].astype(str)
        return df
    rows = []
    for _, interval in ET.iterparse(path, events=("end",)):
        if interval.tag != "interval":
            continue
        begin, end = float(interval.get("begin")), float(interval.get("end"))
        for edge in interval.iter("edge"):
            if edges is None or edge.get("id") in edges:
                rows.append((edge.get("id"), begin, end, *(float(edge.get(a, 0)) for a in attributes)))
        interval.clear()
    return pd.DataFrame(rows, columns=columns)


# Parquet options of an edgeData file: dictionaries and statistics only where they serve (the
# ids; the intervals and edges a reader filters on). Over the float measures, which hardly
# repeat, they cost half the write (0.30 s against 0.14 s for 4 hours of Monaco) for nothing.
WRITE_OPTIONS = dict(compression="zstd", use_dictionary=["interval_id", "edge_id"],
                     write_statistics=["interval_begin", "interval_end", "edge_id"])


class Writer:
    """Per-period rows of every edge into ``path`` (Parquet, SUMO's columns), one row group
    per batch of periods, so that memory holds a batch, not the run; with ``xml``, SUMO's
    ``meandata`` XML of the same rows too, a period at a time (an empty edge with its zeros
    only, as SUMO writes it)."""

    ROWS_PER_GROUP = 262144

    def __init__(self, path: Path, edges: list[str], model: str, xml: Path | None = None):
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.edges, self.model = edges, model
        fields = [("interval_begin", pa.float64()), ("interval_end", pa.float64()), ("interval_id", pa.string()),
                  ("edge_id", pa.dictionary(pa.int32(), pa.string()))]
        fields += [(f"edge_{c}", pa.float64()) for c in KEPT]
        self.schema = pa.schema(fields)
        self._ids = pa.DictionaryArray.from_arrays(pa.array(np.arange(len(edges), dtype=np.int32)),
                                                   pa.array(edges, type=pa.string()))
        self._writer = pq.ParquetWriter(str(path), self.schema, **WRITE_OPTIONS)
        self._batch: list = []
        self._xml = None
        if xml is not None:
            from xml.sax.saxutils import quoteattr

            self._openings = [f"        <edge id={quoteattr(e)} " for e in edges]
            self._xml = open(xml, "w")
            self._xml.write('<?xml version="1.0" encoding="UTF-8"?>\n\n<meandata>\n')

    def add(self, begin: float, end: float, columns: dict[str, np.ndarray]) -> None:
        """One period: ``columns`` maps each of MEASURES and COUNTS to an array over the
        edges (NaN where SUMO leaves a measure out of an empty edge); the Parquet keeps
        ``KEPT``."""
        self._batch.append((begin, end, columns))
        if self._xml is not None:
            self._xml.write(self._interval(begin, end, columns))
        if len(self._batch) * len(self.edges) >= self.ROWS_PER_GROUP:
            self._flush()

    def _flush(self) -> None:
        import pyarrow as pa

        if not self._batch:
            return
        n, periods = len(self.edges), len(self._batch)
        arrays = [pa.array(np.repeat([b for b, _, _ in self._batch], n)),
                  pa.array(np.repeat([e for _, e, _ in self._batch], n)),
                  pa.repeat(pa.scalar(self.model, pa.string()), n * periods),
                  pa.chunked_array([self._ids] * periods).combine_chunks()]
        arrays += [pa.array(np.concatenate([cols[c] for _, _, cols in self._batch]), type=pa.float64())
                   for c in KEPT]
        self._writer.write_table(pa.Table.from_arrays(arrays, schema=self.schema))
        self._batch = []

    def _interval(self, begin: float, end: float, cols: dict) -> str:
        lines = [f'    <interval begin="{begin:.2f}" end="{end:.2f}" id="{self.model}">']
        sampled = cols["sampledSeconds"]
        for i, opening in enumerate(self._openings):
            counted = " ".join(f'{c}="{_count(cols[c][i])}"' for c in COUNTS)
            measured = (" ".join(f'{c}="{cols[c][i]:.4f}"' for c in MEASURES)
                        if sampled[i] > 0 else 'sampledSeconds="0.00"')
            lines.append(f'{opening}{measured} {counted} laneChangedFrom="0" laneChangedTo="0"/>')
        lines.append("    </interval>\n")
        return "\n".join(lines)

    def close(self) -> None:
        self._flush()
        self._writer.close()
        if self._xml is not None:
            self._xml.write("</meandata>\n")
            self._xml.close()


def compact(path: Path) -> None:
    """Rewrite SUMO's own edgeData Parquet with the columns of ``KEPT`` (``run --xml`` keeps
    every attribute in SUMO's XML)."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    table = pq.read_table(path, columns=[*TIMES, *(f"edge_{c}" for c in KEPT)])
    arrays = [pc.cast(table["interval_begin"], pa.float64()), pc.cast(table["interval_end"], pa.float64()),
              table["interval_id"].cast(pa.string()), table["edge_id"].cast(pa.string()).dictionary_encode()]
    arrays += [pc.cast(table[f"edge_{c}"], pa.float64()) for c in KEPT]
    out = pa.Table.from_arrays(arrays, names=table.column_names)
    tmp = Path(path).with_suffix(".compact.parquet")
    pq.write_table(out, tmp, **WRITE_OPTIONS)
    tmp.replace(path)


def _count(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:.3f}"
