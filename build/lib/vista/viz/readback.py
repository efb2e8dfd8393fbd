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


def read_blueprint_views(path: str | os.PathLike) -> list[list[dict]]:
    """The views of every blueprint stored in an .rrd file: one list per blueprint (in the
    order Rerun's reader lists them) of {"kind": "3D" | "2D" | "TimeSeries" | ..., "name",
    "origin", "contents": [entity queries]}."""
    from rerun.chunk import RrdReader

    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"recording {str(path)!r} does not exist")
    reader = RrdReader(path)
    result = []
    for store in reader.blueprints():
        views: dict[str, dict] = {}
        for chunk in reader.stream(store=store).to_chunks():
            entity = chunk.entity_path.lstrip("/")
            if not entity.startswith("view/"):
                continue
            view = views.setdefault(entity.split("/")[1], {"contents": []})
            batch = chunk.to_record_batch()
            for name, column in zip(batch.schema.names, batch.columns):
                if not (name.startswith("ViewBlueprint:") or name.startswith("ViewContents:")):
                    continue
                values = [v for row in column.to_pylist() if row for v in row]
                if name == "ViewBlueprint:class_identifier" and values:
                    view["kind"] = values[-1]
                elif name == "ViewBlueprint:display_name" and values:
                    view["name"] = values[-1]
                elif name == "ViewBlueprint:space_origin" and values:
                    view["origin"] = values[-1]
                elif name == "ViewContents:query":
                    view["contents"].extend(values)
        result.append(list(views.values()))
    return result
