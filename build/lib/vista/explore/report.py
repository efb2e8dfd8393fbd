"""Aggregate a folder of search episodes: per method and map SR with 95 % Wilson intervals, TTR
over successes, SPL, collisions, wrong detections and timeouts; Table I's per-target breakdown;
VISTA against each baseline on the same episodes (exact McNemar test); the SR plot.

    python -m experiments.explore report outputs/explore/sweep        # report.md, sr.png in that folder
    write_report("outputs/explore/sweep", out=None, treatment="vista")

Episodes are every results.json under the folder (any depth), validated against the episode
schema; an episode found twice (same method, scene, scene seed, target, query and seed) counts
once, the file modified last winning (with a note on stderr).

Paired comparison: on the episodes both methods ran (same scene, seed, query), b = episodes only
the treatment solved, c = episodes only the baseline solved; the exact two-sided McNemar p-value
is the binomial test of b against b + c at 1/2 (no test without a discordant pair).
"""

from __future__ import annotations

import argparse
import pathlib
from collections import defaultdict

import numpy as np

from vista.explore.results import validate_results
from vista.metrics.search import SearchOutcome, summarize_search
from vista.study.collect import collect_trials
from vista.study.provenance import short
from vista.study.results import write_text
from vista.study.tables import markdown_table, pm

__all__ = ["collect_episodes", "main", "paired_outcomes", "summary_rows", "write_report"]


# Rows follow this method order (others after them, by name).
METHOD_ORDER = ("vista", "rtguide", "semantic", "frontier", "random")
MAP_ORDER = ("easy", "hard")
DISTANCE_ORDER = ("close", "medium", "far")


def _rank(name: str, order) -> tuple:
    return (order.index(name), "") if name in order else (len(order), str(name))


def episode_key(record: dict) -> tuple:
    """What identifies an episode across files: (method, map, scene seed, target, query, seed)."""
    s = record["scene"]
    return (record["method"], s["name"], int(s["seed"]), record["target"], record["query"], int(record["seed"]))


def collect_episodes(root) -> list[dict]:
    """Every complete episode record under `root` (module docstring), each with `_file`, `_code`
    and `_device` (vista.study.collect)."""
    return list(collect_trials(root, validate=validate_results, key=episode_key).values())


def _outcome(record: dict) -> SearchOutcome:
    time = record["ttr"] if record["success"] else record["end_time"]
    return SearchOutcome(bool(record["success"]), float(time), float(record["path_length"]), record["shortest_path"],
                         record["failure"])


def summary_rows(records: list[dict], by: tuple[str, ...] = ("map", "method"), level: float = 0.95) -> list[dict]:
    """One row per group (`map` = scene name, `target`, `distance`, `method`) with the summary."""
    fields = {"map": lambda r: r["scene"]["name"], "method": lambda r: r["method"], "target": lambda r: r["target"],
              "distance": lambda r: r["scene"]["distance_class"], "query": lambda r: r["query"]}
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for record in records:
        groups[tuple(fields[name](record) for name in by)].append(record)
    rows = []
    orders = {"map": MAP_ORDER, "method": METHOD_ORDER, "distance": DISTANCE_ORDER}
    for key in sorted(groups, key=lambda k: tuple(_rank(v, orders.get(f, ())) for f, v in zip(by, k))):
        members = groups[key]
        s = summarize_search([_outcome(r) for r in members], level)
        wrong = sum(1 for r in members for d in r["detections"] if d["confirmed"] and not d["correct"])
        rtf = [r["real_time_factor"] for r in members if r["real_time_factor"] is not None]
        rows.append({**dict(zip(by, key)), "episodes": s.episodes, "successes": s.successes, "sr": s.sr,
                     "sr_low": s.sr_low, "sr_high": s.sr_high, "ttr": s.ttr, "spl": s.spl,
                     "collisions": s.count("collision"), "wrong_detections": s.count("wrong_detection"),
                     "wrong_confirmed": wrong, "timeouts": s.count("timeout"),
                     "real_time_factor": float(np.mean(rtf)) if rtf else None})
    return rows


def paired_outcomes(records: list[dict], treatment: str) -> list[dict]:
    """Per map and baseline: paired episodes, b (treatment only), c (baseline only), McNemar p."""
    from scipy.stats import binomtest

    index = {episode_key(r): r for r in records}
    rows = []
    maps = sorted({r["scene"]["name"] for r in records}, key=lambda m: _rank(m, MAP_ORDER))
    methods = sorted({r["method"] for r in records} - {treatment}, key=lambda m: _rank(m, METHOD_ORDER))
    for name in maps:
        for baseline in methods:
            b = c = n = 0
            for key, record in index.items():
                if key[0] != treatment or key[1] != name:
                    continue
                other = index.get((baseline, *key[1:]))
                if other is None:
                    continue
                n += 1
                b += int(record["success"] and not other["success"])
                c += int(other["success"] and not record["success"])
            if n == 0:
                continue
            p = float(binomtest(b, b + c, 0.5).pvalue) if b + c else None
            rows.append({"map": name, "baseline": baseline, "pairs": n, "treatment_only": b, "baseline_only": c,
                         "p": p})
    return rows


def _sr(row: dict) -> str:
    return f"{100 * row['sr']:.1f} [{100 * row['sr_low']:.1f}, {100 * row['sr_high']:.1f}]"


def _ttr(row: dict) -> str:
    return "n/a" if row["ttr"] is None else f"{pm(row['ttr'], 1)} (n={row['successes']})"


def _spl(row: dict) -> str:
    return pm((100 * row["spl"][0], 100 * row["spl"][1]), 1)


def write_report(root, out=None, *, treatment: str = "vista", level: float = 0.95) -> str:
    """report.md and sr.png of the episodes under `root` (into `out`, default `root`); returns the text."""
    from vista.explore.plots import plot_success_rates

    records = collect_episodes(root)
    out = pathlib.Path(out or root)
    out.mkdir(parents=True, exist_ok=True)
    main_rows = summary_rows(records, ("map", "method"), level)
    lines = [f"# Object search: {len(records)} episodes under {root}", "",
             f"Per method and map; SR with its {int(round(100 * level))} % Wilson interval, TTR (s) over successes, "
             "SPL (%) over all episodes (mean ± population std).", ""]
    lines.append(markdown_table(
        ["map", "method", "episodes", "SR %", "TTR s", "SPL %", "collisions", "wrong detections", "timeouts",
         "real-time x"],
        [[r["map"], r["method"], r["episodes"], _sr(r), _ttr(r), _spl(r), r["collisions"], r["wrong_detections"],
          r["timeouts"], "n/a" if r["real_time_factor"] is None else f"{r['real_time_factor']:.2f}"]
         for r in main_rows]))
    lines += ["", "Per target (the paper's Table I layout):", ""]
    target_rows = summary_rows(records, ("map", "target", "distance", "method"), level)
    lines.append(markdown_table(
        ["map", "target", "distance", "method", "episodes", "SR %", "TTR s", "SPL %"],
        [[r["map"], r["target"], r["distance"], r["method"], r["episodes"], _sr(r), _ttr(r), _spl(r)]
         for r in target_rows]))
    paired = paired_outcomes(records, treatment)
    if paired:
        lines += ["", f"{treatment} against each baseline on the same episodes (b: only {treatment} succeeded, "
                  "c: only the baseline; exact McNemar p):", ""]
        lines.append(markdown_table(
            ["map", "baseline", "pairs", "b", "c", "p"],
            [[r["map"], r["baseline"], r["pairs"], r["treatment_only"], r["baseline_only"],
              "n/a" if r["p"] is None else f"{r['p']:.3g}"] for r in paired]))
    codes = sorted({short(r["_code"]) for r in records})
    devices = sorted({r["device"] for r in records})
    lines += ["", f"Code: {', '.join(codes)}; devices: {', '.join(devices)}.", "", "![SR per method and map](sr.png)"]
    text = "\n".join(lines) + "\n"
    write_text(out / "report.md", text)
    plot_success_rates(main_rows, out / "sr.png")
    return text


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m experiments.explore report",
                                     description="Aggregate object-search episodes (results.json files) under DIR.")
    parser.add_argument("dir", help="folder holding results.json files (any depth)")
    parser.add_argument("--out", default=None, help="where report.md and sr.png go (default: DIR)")
    parser.add_argument("--treatment", default="vista", help="method compared against every other (default vista)")
    parser.add_argument("--level", type=float, default=0.95, help="confidence level of the intervals")
    args = parser.parse_args(argv)
    print(write_report(args.dir, args.out, treatment=args.treatment, level=args.level))


if __name__ == "__main__":
    main()
