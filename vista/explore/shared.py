"""Study machinery the explore study needs until `vista.study` (issue 17) is on main.

    write_json(path, document) / write_text(path, text)   atomic rewrites (temp file, fsync, os.replace)
    load_json(path)                                      None when absent or unreadable (logged, counted)
    code_version()                                       {"version", "commit", "dirty", "source"}
    markdown_table(header, rows), pm((mean, std), digits)
    Progress(total, label)                               a terminal bar plus one line per finished unit

Every name here has the signature and behaviour of its counterpart in vista.study (results,
provenance, tables, progress), so that moving to it is an import change: when vista.study lands,
this module becomes re-exports of it and then goes.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.metadata
import json
import logging
import os
import pathlib
import subprocess
import sys
import time

log = logging.getLogger(__name__)

__all__ = ["Progress", "code_version", "load_json", "markdown_table", "pm", "short", "write_json", "write_text"]

unreadable_files = 0  # results files load_json could not parse (each logged)


def write_text(path, text: str) -> None:
    """Write `text` to `path` atomically (a reader sees the old or the new file, never a part)."""
    path = pathlib.Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def write_json(path, document: dict) -> None:
    write_text(path, json.dumps(document, indent=1))


def load_json(path) -> dict | None:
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


# The folders whose files make the numbers.
CODE_PACKAGES = ("vista", "vista_kernels", "experiments")


def _code_dirs() -> dict[str, pathlib.Path]:
    dirs = {name: pathlib.Path(importlib.import_module(name).__file__).resolve().parent for name in CODE_PACKAGES}
    configs = dirs["vista"].parent / "configs"
    if configs.is_dir():
        dirs["configs"] = configs
    return dirs


def _source_hash(dirs: dict[str, pathlib.Path]) -> str:
    digest = hashlib.sha256()
    for name, root in sorted(dirs.items()):
        files = sorted(p for p in root.rglob("*") if p.suffix in (".py", ".yaml") and p.is_file()
                       and "__pycache__" not in p.parts)
        for path in files:
            digest.update(f"{name}/{path.relative_to(root).as_posix()}\0".encode())
            digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def _git(root: pathlib.Path, *args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


@functools.cache
def code_version() -> dict:
    """{"version", "commit", "dirty", "source"} of the running code: `source` hashes every .py /
    .yaml file of vista, vista_kernels, experiments and configs (resume compares it); commit and
    dirty are None outside a git checkout."""
    dirs = _code_dirs()
    root = dirs["vista"].parent
    commit = dirty = None
    top = _git(root, "rev-parse", "--show-toplevel")
    if top is not None and pathlib.Path(top).resolve() == root:
        commit = _git(root, "rev-parse", "HEAD")
        paths = [str(p.relative_to(root)) for p in dirs.values() if p.is_relative_to(root)]
        status = _git(root, "status", "--porcelain", "--untracked-files=no", "--", *paths)
        dirty = None if status is None else bool(status)
    try:
        version = importlib.metadata.version("vista")
    except importlib.metadata.PackageNotFoundError:
        version = None
    return {"version": version, "commit": commit, "dirty": dirty, "source": _source_hash(dirs)}


def short(code: dict | None) -> str:
    """A code version for tables: "ce9347d", "ce9347d+dirty", "v0.1.0 src 3f2a91c" or "legacy"."""
    if not code:
        return "legacy"
    if code.get("commit"):
        return code["commit"][:7] + ("+dirty" if code.get("dirty") else "")
    return f"v{code.get('version')} src {str(code.get('source', ''))[:7]}"


def markdown_table(header: list[str], rows: list[list]) -> str:
    """A GitHub markdown table (cells are str()-ed; | inside a cell is escaped)."""
    def cell(value) -> str:
        return str(value).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        if len(row) != len(header):
            raise ValueError(f"rows: expected {len(header)} cells per row, got {len(row)}: {row!r}")
        lines.append("| " + " | ".join(cell(v) for v in row) + " |")
    return "\n".join(lines)


def pm(value: tuple[float, float] | None, digits: int) -> str:
    """"mean ± std", or "n/a" for None."""
    return "n/a" if value is None else f"{value[0]:.{digits}f} ± {value[1]:.{digits}f}"


def _clock(seconds: float) -> str:
    seconds = int(max(seconds, 0))
    return f"{seconds // 3600:d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class Progress:
    """A bar redrawn in place on a terminal (nothing in log files) and one line per `note`."""

    def __init__(self, total: float, label: str, stream=None, *, bar: bool | None = None, width: int = 24):
        self.total = max(float(total), 1e-9)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.bar = bool(getattr(self.stream, "isatty", lambda: False)()) if bar is None else bar
        self.width = width
        self.done = 0.0
        self.start = time.perf_counter()
        self._drawn = 0.0

    def line(self) -> str:
        fraction = min(self.done / self.total, 1.0)
        filled = int(round(fraction * self.width))
        elapsed = time.perf_counter() - self.start
        eta = _clock(elapsed * (1 - fraction) / fraction) if fraction > 0 else "?"
        return (f"{self.label} [{'#' * filled}{'.' * (self.width - filled)}] {self.done:.0f}/{self.total:.0f} "
                f"{_clock(elapsed)} elapsed, ETA {eta}")

    def advance(self, count: float = 1) -> None:
        self.done += count
        now = time.perf_counter()
        if self.bar and (now - self._drawn >= 0.5 or self.done >= self.total):
            self._drawn = now
            self.stream.write("\r" + self.line() + "\x1b[K")
            self.stream.flush()

    def note(self, text: str) -> None:
        if self.bar:
            self.stream.write("\r\x1b[K")
        self.stream.write(f"{self.label}: {text}\n")
        if self.bar:
            self.stream.write(self.line())
        self.stream.flush()

    def close(self) -> None:
        if self.bar:
            self.stream.write("\n")
            self.stream.flush()
