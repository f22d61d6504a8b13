"""A run's edge table, stored and read.

One row per (model, edge, base period) with the columns of ``measures.COLUMNS``, stored as
a Parquet dataset partitioned by model (``edges/model=<name>/part-0.parquet``: typed, zstd,
the edge ids dictionary-encoded), written one model at a time so that a run never holds
more than one model's series. Analysis reads it lazily: the models, edges and columns it
asks for, one model at a time, aggregated as it goes (``aggregated``), so its memory grows
with what it shows, not with edges x periods x models. Runs made before it hold one
``edges.csv``; they are read whole, with ``measures.read_table``'s checks, and ``liftbench
export --csv`` writes that file for any run.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from . import measures
from .errors import UserError

DIRECTORY = "edges"
CSV = "edges.csv"
ROW_GROUP = 131072


def part(model: str) -> str:
    """The file of ``model``'s rows, relative to the run folder."""
    return f"{DIRECTORY}/model={model}/part-0.parquet"


def write_model(series: pd.DataFrame, folder: Path, model: str) -> str:
    """Write one model's tidy series (``measures.edge_series``) as its partition; its name."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = folder / part(model)
    path.parent.mkdir(parents=True, exist_ok=True)
    frame = series.drop(columns="model").reset_index(drop=True)
    table = pa.Table.from_pandas(frame, preserve_index=False)
    table = table.set_column(table.schema.get_field_index("edge"), "edge",
                             table["edge"].cast(pa.string()).dictionary_encode())
    pq.write_table(table, path, compression="zstd", row_group_size=ROW_GROUP)
    return part(model)


class EdgeTable:
    """A run's edge table: ``open`` picks the Parquet dataset, or an older run's CSV."""

    def __init__(self, folder: Path, models: list[str], horizon: float, base: float, csv: pd.DataFrame | None):
        self.folder, self.models, self.horizon, self.base = Path(folder), list(models), horizon, base
        self._csv = csv
        self._edges: list[str] | None = None

    @classmethod
    def open(cls, folder: Path, models: list[str], horizon: float, base: float) -> "EdgeTable":
        folder = Path(folder)
        if (folder / DIRECTORY).is_dir():
            table = cls(folder, models, horizon, base, None)
            for model in models:
                table._check(model)
            return table
        return cls(folder, models, horizon, base, measures.read_table(folder / CSV, models, horizon, base))

    @property
    def files(self) -> list[str]:
        """The stored files, relative to the run folder (the manifest's checksums name them)."""
        return [CSV] if self._csv is not None else [part(m) for m in self.models]

    def _check(self, model: str) -> None:
        """A partition that the run wrote: readable, the columns, one row per edge and period."""
        import pyarrow.parquet as pq

        path = self.folder / part(model)
        try:
            meta = pq.ParquetFile(path).metadata
        except (OSError, ValueError) as exc:
            raise UserError(f"{path}: not a readable Parquet file: {str(exc).splitlines()[0]}") from None
        names = set(meta.schema.names)
        missing = [c for c in measures.COLUMNS if c != "model" and c not in names]
        if missing:
            raise UserError(f"{path}: column {missing[0]!r} is missing")
        periods = math.ceil(self.horizon / self.base - 1e-9)
        if meta.num_rows % periods or meta.num_rows == 0:
            raise UserError(f"{path}: {meta.num_rows} rows, not one per edge and {self.base:g}-s interval "
                            f"({periods} intervals): the file is incomplete")

    @property
    def edges(self) -> list[str]:
        """Every edge, in the table's order."""
        if self._edges is None:
            if self._csv is not None:
                self._edges = list(dict.fromkeys(self._csv["edge"]))
            else:
                column = self._read(self.models[0], None, ["edge"])
                self._edges = list(dict.fromkeys(column["edge"]))
        return self._edges

    def _read(self, model: str, edges, columns) -> pd.DataFrame:
        import pyarrow.compute as pc
        import pyarrow.parquet as pq

        path = self.folder / part(model)
        try:
            table = pq.read_table(path, columns=columns)
        except (OSError, ValueError) as exc:
            raise UserError(f"{path}: not a readable Parquet file: {str(exc).splitlines()[0]}") from None
        if edges is not None:
            import pyarrow as pa

            table = table.filter(pc.is_in(table["edge"].cast(pa.string()), value_set=pa.array(list(edges), pa.string())))
        df = table.to_pandas()
        if "edge" in df:
            df["edge"] = df["edge"].astype(str)
        return df

    def read(self, models, edges=None, columns=None) -> pd.DataFrame:
        """The rows of ``models`` (and ``edges``, if given): ``columns`` (default all) and
        the model, in ``measures.COLUMNS``'s order."""
        wanted = [c for c in measures.COLUMNS if columns is None or c in columns or c == "model"]
        if self._csv is not None:
            df = self._csv[self._csv["model"].isin(models)]
            if edges is not None:
                df = df[df["edge"].isin(edges)]
            return df[wanted].reset_index(drop=True)
        stored = [c for c in wanted if c != "model"]
        frames = []
        for model in models:
            df = self._read(model, edges, stored)
            df.insert(0, "model", model)
            frames.append(df)
        return pd.concat(frames, ignore_index=True)[wanted] if frames else pd.DataFrame(columns=wanted)

    def aggregated(self, models, edges, period: float) -> pd.DataFrame:
        """The series of ``models`` on ``edges`` aggregated to ``period`` seconds, a model
        at a time (only the aggregate of each is held)."""
        frames = [measures.aggregate(self.read([m], edges), period) for m in models]
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=measures.COLUMNS)

    def mean_density(self, models) -> pd.Series:
        """Per edge, the mean density over the rows of ``models`` (edge order kept)."""
        total = None
        for m in models:
            df = self.read([m], None, ["edge", "density"])
            sums = df.groupby("edge", sort=False)["density"].agg(["sum", "count"])
            total = sums if total is None else total.add(sums, fill_value=0.0)
        if total is None:
            return pd.Series(dtype=float)
        order = [e for e in self.edges if e in total.index]
        total = total.loc[order]
        return total["sum"] / total["count"].replace(0, np.nan)


def export_csv(table: EdgeTable, path: Path) -> Path:
    """The whole table as one CSV (``edges.csv``'s format), a model at a time."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as fh:
        for i, model in enumerate(table.models):
            table.read([model]).to_csv(fh, index=False, header=i == 0, float_format="%.6g")
    return path
