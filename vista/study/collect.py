"""Gather a study's results.json files under a folder (any depth) for a report.

    from vista.study.collect import collect_trials
    trials = collect_trials(root, validate=validate_results, key=lambda t: (t["scene"], t["method"], t["seed"]))
    trials[("sim_default_0", "vista", 0)]["_file"], ["_code"]   # where it came from, which code

Complete trials only. A trial found in several files (a single run and a sweep, or a copy) counts
once: the file modified last wins, and a note goes to stderr. Each trial carries `_file` (its
results.json) and `_code` (the code version that ran it: the trial's own `code` when a resume kept
it across a code change, else the document's; None for legacy files) for the report.
"""

from __future__ import annotations

import json
import pathlib
import sys
from collections.abc import Callable

from vista.study.results import code_of


def results_files(root: str | pathlib.Path) -> list[pathlib.Path]:
    """Every results.json under `root`, oldest first (by modification time)."""
    root = pathlib.Path(root)
    if not root.exists():
        raise FileNotFoundError(f"dir: {str(root)!r} does not exist")
    files = sorted(root.rglob("results.json"), key=lambda p: (p.stat().st_mtime, str(p)))
    if not files:
        raise FileNotFoundError(f"dir: no results.json under {str(root)!r}")
    return files


def read_document(path: str | pathlib.Path, validate: Callable[[dict], None]) -> dict:
    """The results.json document at `path`, checked by `validate`; errors name the file."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"results: {path} does not exist")
    try:
        document = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not valid JSON ({error})") from error
    try:
        validate(document)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from error
    return document


def collect_trials(root: str | pathlib.Path, *, validate: Callable[[dict], None], key: Callable[[dict], tuple]) -> dict[tuple, dict]:
    """{key(trial): trial} of the complete trials under `root` (documents checked by `validate`)."""
    trials: dict[tuple, dict] = {}
    for path in results_files(root):
        document = read_document(path, validate)
        code = code_of(document)
        for trial in document["trials"]:
            if not trial["complete"]:
                continue
            k = key(trial)
            if k in trials:
                print(f"note: {k} in {trials[k]['_file']} and {path}; using the latter", file=sys.stderr)
            trials[k] = dict(trial, _file=str(path), _code=trial.get("code", code), _device=document.get("device"))
    return trials
