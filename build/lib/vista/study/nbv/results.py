"""The NBV study's results.json: schema, check, per-run table and plot.

One results.json per run directory holds one trial per method:

    {"schema": "vista.nbv/3", "code": {version, commit, dirty, source}, "scene", "seed", "device",
     "protocol": {...}, "methods": [...], "complete": bool,
     "trials": [{"scene", "method", "seed", "params", "initial_views", "initial_names",
                 "init_points", "warmup_seconds", "rounds": [{..., "coverage": {...}}],
                 "evaluations": [...], "splat": {"ply", "checkpoint"}, "complete"}]}

Schema history, every version read by the check and the report:
- "vista.nbv/3": every round carries `coverage` ({test_pixels, unobserved_pixels,
  covered_pixels, unobserved_share, covered_share}, vista.map.coverage), and the protocol its
  map (`coverage`).
- "vista.nbv/2": code version, "params", "warmup_seconds", "init_points", "splat"; no coverage.
- "vista.nbv/1" (legacy: no "code", trials keep their parameters under "scorer", no
  "warmup_seconds" / "init_points" / "splat"; early files also lack "train_seconds" and
  "num_gaussians"): never resumed from.
"""

from __future__ import annotations

import math
import pathlib

from vista.study.results import write_json
from vista.study.tables import markdown_table

SCHEMA = "vista.nbv/3"
EARLIER_SCHEMAS = ("vista.nbv/2",)  # code version and params, no rounds[].coverage
LEGACY_SCHEMAS = ("vista.nbv/1",)  # no code version
COVERAGE_COUNTS = ("test_pixels", "unobserved_pixels", "covered_pixels")


class Results:
    """The results.json document of one run directory, rewritten atomically after every change."""

    def __init__(self, path: pathlib.Path, header: dict):
        self.path = pathlib.Path(path)
        self.data = {"schema": SCHEMA, **header, "complete": False, "trials": []}

    def trial(self, record: dict) -> dict:
        self.data["trials"].append(record)
        self.save()
        return record

    def save(self) -> None:
        write_json(self.path, self.data)


def validate_results(data: dict) -> None:
    """Schema check of a results.json document (current, earlier or legacy); ValueError names the field."""

    def need(obj, key, types, where):
        if key not in obj:
            raise ValueError(f"{where}: missing {key!r}")
        if not isinstance(obj[key], types):
            raise ValueError(f"{where}.{key}: expected {types}, got {type(obj[key]).__name__}")
        return obj[key]

    schema = need(data, "schema", str, "results")
    if schema != SCHEMA and schema not in EARLIER_SCHEMAS + LEGACY_SCHEMAS:
        raise ValueError(f"results.schema: expected {SCHEMA!r} (or earlier {list(EARLIER_SCHEMAS + LEGACY_SCHEMAS)}), got {schema!r}")
    legacy = schema in LEGACY_SCHEMAS
    covered = schema == SCHEMA
    if not legacy:
        code = need(data, "code", dict, "results")
        for key in ("version", "commit", "dirty", "source"):
            if key not in code:
                raise ValueError(f"results.code: missing {key!r}")
    need(data, "complete", bool, "results")
    need(data, "scene", str, "results")
    need(data, "seed", int, "results")
    for t, trial in enumerate(need(data, "trials", list, "results")):
        where = f"results.trials[{t}]"
        need(trial, "method", str, where)
        need(trial, "scene", str, where)
        need(trial, "seed", int, where)
        need(trial, "complete", bool, where)
        need(trial, "initial_views", list, where)
        if not legacy:
            need(trial, "params", dict, where)
            warm = trial.get("warmup_seconds")
            if warm is not None and not (isinstance(warm, (int, float)) and warm >= 0):
                raise ValueError(f"{where}.warmup_seconds: expected a non-negative number or null")
        for r, rnd in enumerate(need(trial, "rounds", list, where)):
            w = f"{where}.rounds[{r}]"
            need(rnd, "round", int, w)
            need(rnd, "selected", list, w)
            need(rnd, "selected_names", list, w)
            if need(rnd, "selection_seconds", (int, float), w) < 0:
                raise ValueError(f"{w}.selection_seconds: negative")
            if covered:
                check_coverage(need(rnd, "coverage", dict, w), f"{w}.coverage")
        for e, ev in enumerate(need(trial, "evaluations", list, where)):
            w = f"{where}.evaluations[{e}]"
            for key in ("round", "num_views", "iteration"):
                need(ev, key, int, w)
            for key in ("psnr", "ssim", "selection_seconds"):
                value = need(ev, key, (int, float), w)
                if not math.isfinite(value):
                    raise ValueError(f"{w}.{key}: not finite")
            if "num_gaussians" in ev or not legacy:
                need(ev, "num_gaussians", int, w)
            if ("train_seconds" in ev or not legacy) and not (isinstance(ev.get("train_seconds"), (int, float)) and ev["train_seconds"] >= 0):
                raise ValueError(f"{w}.train_seconds: expected a non-negative number")
            need(ev, "selected", list, w)
            if ev.get("lpips") is None:
                if not isinstance(ev.get("lpips_reason"), str) or not ev["lpips_reason"]:
                    raise ValueError(f"{w}: lpips is null without lpips_reason")
            elif not isinstance(ev["lpips"], (int, float)):
                raise ValueError(f"{w}.lpips: expected a number or null")


def check_coverage(cov: dict, where: str) -> None:
    """A round's coverage record: counts 0 <= covered <= unobserved <= test pixels, and the shares."""
    for key in COVERAGE_COUNTS:
        if not isinstance(cov.get(key), int) or isinstance(cov[key], bool):
            raise ValueError(f"{where}.{key}: expected an integer, got {cov.get(key)!r}")
    test, unobserved, covered = (cov[key] for key in COVERAGE_COUNTS)
    if not 0 <= covered <= unobserved <= test:
        raise ValueError(f"{where}: expected 0 <= covered_pixels <= unobserved_pixels <= test_pixels, got {covered}, {unobserved}, {test}")
    shares = {"unobserved_share": unobserved / test if test else 0.0, "covered_share": covered / unobserved if unobserved else None}
    for key, expected in shares.items():
        value = cov.get(key, "missing")
        if expected is None:
            if value is not None:
                raise ValueError(f"{where}.{key}: expected null (no unobserved pixel), got {value!r}")
        elif isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isclose(value, expected, rel_tol=1e-9, abs_tol=1e-12):
            raise ValueError(f"{where}.{key}: expected {expected!r} (from the counts), got {value!r}")


def results_table(data: dict) -> str:
    """Markdown table of one run: a row per method and round (the round's last evaluation)."""
    rows = []
    for trial in data["trials"]:
        last = {}
        for ev in trial["evaluations"]:
            last[ev["round"]] = ev
        for rnd, ev in sorted(last.items()):
            lp = "n/a" if ev["lpips"] is None else f"{ev['lpips']:.4f}"
            rows.append([trial["method"], rnd, ev["num_views"], ev["iteration"], f"{ev['psnr']:.3f}", f"{ev['ssim']:.4f}", lp,
                         f"{ev['selection_seconds']:.3f}"])
    table = markdown_table(["method", "round", "views", "iteration", "PSNR", "SSIM", "LPIPS", "selection s"], rows)
    warm = [f"{t['method']} {t['warmup_seconds']:.2f} s" for t in data["trials"] if t.get("warmup_seconds") is not None]
    notes = {ev.get("lpips_reason") for t in data["trials"] for ev in t["evaluations"] if ev.get("lpips") is None}
    text = f"Scene {data['scene']}, seed {data['seed']}, device {data.get('device', '?')}\n\n{table}"
    if warm:
        text += "\n\nUntimed warm-up before round 1 (kernel compilation / loading): " + ", ".join(warm)
    if notes:
        text += f"\n\nLPIPS n/a: {sorted(notes)[0]}"
    return text


def plot_psnr(data: dict, path: pathlib.Path) -> None:
    """Test PSNR against training iterations, one line per method of one run."""
    from vista.study.plots import mean_curves

    series = {t["method"]: ([ev["iteration"] for ev in t["evaluations"]], [[ev["psnr"] for ev in t["evaluations"]]]) for t in data["trials"]}
    mean_curves({f"{data['scene']} (seed {data['seed']})": series}, path, xlabel="training iteration", ylabel="test PSNR (dB)")
