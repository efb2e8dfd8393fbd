"""Reading a recording back (tests, notebooks, post-hoc analysis) with Rerun's RRD reader.

`read_recording(path)` returns {entity path: {column: [one value per logged row]}} for the
first recording store in the file, with entity paths written without the leading "/" (as
they are logged). Component columns are named like Rerun names them ("Points3D:positions");
timeline columns by the timeline ("step", "time"); duration timelines come back in seconds,
sequence timelines as integers. Rows of an entity keep the order of the file's chunks.
"""

from __future__ import annotations

import os
import pathlib


def read_recording(path: str | os.PathLike) -> dict[str, dict[str, list]]:
    """All rows of every entity of the first recording in an .rrd file (see module docstring)."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"recording {str(path)!r} does not exist")
    entities: dict[str, dict[str, list]] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        batch = chunk.to_record_batch()
        columns = entities.setdefault(chunk.entity_path.lstrip("/"), {})
        for name, column in zip(batch.schema.names, batch.columns):
            if name.startswith("rerun.controls") or name == "log_time":
                continue
            if pa.types.is_duration(column.type):
                values = [None if v is None else v * 1e-9 for v in column.cast(pa.int64()).to_pylist()]
            elif pa.types.is_timestamp(column.type):
                values = column.cast(pa.int64()).to_pylist()
            else:
                values = column.to_pylist()
            columns.setdefault(name, []).extend(values)
    return entities
