"""Results files that survive interruption: atomic JSON rewrites and tolerant loading.

    from vista.study.results import load_json, write_json
    write_json(path, document)        # temp file in the same folder, fsync, os.replace
    previous = load_json(path)        # None when absent or unreadable (with a warning)

Every study writes one results.json per run directory and rewrites it after each finished
unit of work (an evaluation, an episode), so a killed job keeps everything it finished and a
reader never sees half a file. A document records the code that made it under "code"
(`vista.study.provenance.code_version`); documents without it are *legacy* (written before the
field existed) and are read, reported as such, and never resumed from.
"""

from __future__ import annotations

import json
import logging
import os
import pathlib

log = logging.getLogger(__name__)

LEGACY = "legacy"
unreadable_files = 0  # how many results files load_json could not parse (each logged)


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write `text` to `path` atomically (a reader sees the old or the new file, never a part)."""
    path = pathlib.Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def write_json(path: str | os.PathLike, document: dict) -> None:
    write_text(path, json.dumps(document, indent=1))


def load_json(path: str | os.PathLike) -> dict | None:
    """The document at `path`; None when the file is absent, or unreadable (logged and counted)."""
    global unreadable_files
    path = pathlib.Path(path)
    if not path.is_file():
        return None
    try:
        document = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        unreadable_files += 1
        log.warning("%s is unreadable (%s); treating it as absent", path, error)
        return None
    if not isinstance(document, dict):
        unreadable_files += 1
        log.warning("%s does not hold a JSON object; treating it as absent", path)
        return None
    return document


def code_of(document: dict) -> dict | None:
    """The code version a document records, or None for a legacy document."""
    code = document.get("code")
    return code if isinstance(code, dict) and code.get("source") else None
