"""Each model's stays (per vehicle and edge: when it came onto the edge and when it left,
empty if still on it at the horizon), stored as Parquet.

SUMO's models and uxsim write ``stays.csv`` as they go (a row per stay, streamed: SUMO's
from its vehroutes, uxsim's from its own records); ``store`` turns it into ``stays.parquet``
once the model has finished (vehicle and edge ids dictionary-encoded, zstd). LIFT writes
``stays.parquet`` itself (``lift.output.StayLog``). ``read`` reads either, so runs made
before keep reading.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from . import STAY_COLUMNS, STAYS, STAYS_PARQUET


def store(folder: Path) -> None:
    """``folder``'s stays.csv as stays.parquet (nothing if the model wrote none)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    source = Path(folder) / STAYS
    if not source.is_file():
        return
    df = pd.read_csv(source, dtype={"vehicle": str, "edge": str}, keep_default_na=False, na_values={"out": [""]})
    table = pa.table({"vehicle": pa.array(df["vehicle"], pa.string()).dictionary_encode(),
                      "edge": pa.array(df["edge"], pa.string()).dictionary_encode(),
                      "in": pa.array(df["in"].astype(float)), "out": pa.array(df["out"].astype(float))})
    pq.write_table(table, Path(folder) / STAYS_PARQUET, compression="zstd")
    source.unlink()


def path(folder: Path) -> Path:
    """A model folder's stays file: its Parquet, or an older run's CSV."""
    parquet, csv = Path(folder) / STAYS_PARQUET, Path(folder) / STAYS
    return csv if csv.is_file() and not parquet.is_file() else parquet


def read(file: Path, edges=None) -> pd.DataFrame:
    """vehicle, edge, in, out (NaN: still on the edge at the horizon), of ``edges`` if given."""
    if Path(file).suffix == ".parquet":
        import pyarrow.parquet as pq

        filters = [("edge", "in", list(edges))] if edges is not None else None
        df = pq.read_table(file, filters=filters).to_pandas()
        df["vehicle"], df["edge"] = df["vehicle"].astype(str), df["edge"].astype(str)
    else:
        df = pd.read_csv(file, dtype={"vehicle": str, "edge": str})
        if edges is not None:
            df = df[df["edge"].isin(list(edges))]
    return df[STAY_COLUMNS].reset_index(drop=True)
