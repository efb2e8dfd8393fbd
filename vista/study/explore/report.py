"""Aggregate a folder of search episodes: per method and map SR with 95 % Wilson intervals, TTR
over successes, SPL, collisions, wrong detections and timeouts; Table I's per-target breakdown;
a per-query table where a target was searched under several queries (paraphrases); VISTA
against each baseline on the same episodes (exact McNemar test); the perception trace
(where the target was lost, `perception_rows`); the SR plot.

    python -m experiments.explore report outputs/explore/sweep        # report.md, sr.png in that folder
    write_report("outputs/explore/sweep", out=None, treatment="vista")

Episodes are every results.json under the folder (any depth), validated against the episode
schema; an episode found twice (same method, scene, scene seed, target, query and seed) counts
once, the file modified last winning (with a note on stderr).

Paired comparison: on the episodes both methods ran (same scene, seed, query), b = episodes only
the treatment solved, c = episodes only the baseline solved; the exact two-sided McNemar p-value
is the binomial test of b against b + c at 1/2 (no test without a discordant pair).

Perception (vista.explore.trace): per method and map, the episodes whose target reached each
stage (seen in a frame, in the map, detected, confirmed), the median latency between
consecutive stages over the episodes that reached both, and the episodes with the target in
the map but never confirmed by their closest miss (trace.closest_miss: the rule that failed at
the correct detection that came closest, or "never detected"). Results of the earlier schema
(vista.explore/1) have no camera-frame trace: their "seen" and pixels -> voxels say n/a, and
their other stages come from the replans and detections they hold.
"""

from __future__ import annotations

import argparse
import pathlib
from collections import defaultdict

import numpy as np

from vista.explore.trace import EVENTS, NEVER_DETECTED, closest_miss, events
from vista.metrics.search import SearchOutcome, summarize_search
from vista.online.config import PERCEPTIONS
from vista.plan.detect import CONFIRM_RULES
from vista.study.collect import collect_trials
from vista.study.explore.results import validate_results
from vista.study.provenance import short
from vista.study.results import write_text
from vista.study.tables import markdown_table, pm

__all__ = ["MISSES", "collect_episodes", "main", "paired_outcomes", "perception_rows", "perception_text",
           "summary_rows", "write_report"]


# Rows follow this method order (others after them, by name).
METHOD_ORDER = ("vista", "rtguide", "semantic", "frontier", "random")
MAP_ORDER = ("easy", "hard")
DISTANCE_ORDER = ("close", "medium", "far")


# The closest-miss classes of the perception breakdown, in column order.
MISSES = (NEVER_DETECTED, *CONFIRM_RULES)
# Latencies between consecutive events (vista.explore.trace.EVENTS).
LATENCIES = tuple(zip(EVENTS[:-1], EVENTS[1:]))


def _rank(name: str, order) -> tuple:
    return (order.index(name), "") if name in order else (len(order), str(name))


def perception_of(record: dict) -> str:
    """The episode's perception rung (`config.perception`; records from before the ladder: learned)."""
    return record.get("config", {}).get("perception", "learned")


def episode_key(record: dict) -> tuple:
    """What identifies an episode across files: (method, map, scene seed, target, query, seed,
    perception rung)."""
    s = record["scene"]
    return (record["method"], s["name"], int(s["seed"]), record["target"], record["query"], int(record["seed"]),
            perception_of(record))


def collect_episodes(root) -> list[dict]:
    """Every complete episode record under `root` (module docstring), each with `_file`, `_code`
    and `_device` (vista.study.collect)."""
    return list(collect_trials(root, validate=validate_results, key=episode_key).values())


def _outcome(record: dict) -> SearchOutcome:
    time = record["ttr"] if record["success"] else record["end_time"]
    return SearchOutcome(bool(record["success"]), float(time), float(record["path_length"]), record["shortest_path"],
                         record["failure"])


def _groups(records: list[dict], by: tuple[str, ...]) -> list[tuple[tuple, list[dict]]]:
    fields = {"map": lambda r: r["scene"]["name"], "method": lambda r: r["method"], "target": lambda r: r["target"],
              "distance": lambda r: r["scene"]["distance_class"], "query": lambda r: r["query"],
              "perception": perception_of}
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for record in records:
        groups[tuple(fields[name](record) for name in by)].append(record)
    orders = {"map": MAP_ORDER, "method": METHOD_ORDER, "distance": DISTANCE_ORDER, "perception": PERCEPTIONS}
    keys = sorted(groups, key=lambda k: tuple(_rank(v, orders.get(f, ())) for f, v in zip(by, k)))
    return [(key, groups[key]) for key in keys]


def summary_rows(records: list[dict], by: tuple[str, ...] = ("map", "method"), level: float = 0.95) -> list[dict]:
    """One row per group (`map` = scene name, `target`, `distance`, `method`) with the summary."""
    rows = []
    for key, members in _groups(records, by):
        s = summarize_search([_outcome(r) for r in members], level)
        wrong = sum(1 for r in members for d in r["detections"] if d["confirmed"] and not d["correct"])
        rtf = [r["real_time_factor"] for r in members if r["real_time_factor"] is not None]
        rows.append({**dict(zip(by, key)), "episodes": s.episodes, "successes": s.successes, "sr": s.sr,
                     "sr_low": s.sr_low, "sr_high": s.sr_high, "ttr": s.ttr, "spl": s.spl,
                     "collisions": s.count("collision"), "wrong_detections": s.count("wrong_detection"),
                     "wrong_confirmed": wrong, "timeouts": s.count("timeout"),
                     "real_time_factor": float(np.mean(rtf)) if rtf else None})
    return rows


def perception_rows(records: list[dict], by: tuple[str, ...] = ("map", "method")) -> list[dict]:
    """One row per group of the perception trace (module docstring): `episodes`, `traced` (with a
    camera-frame trace), `seen` (of the traced; None when none is), `in_map`, `detected`,
    `confirmed`; `latency[(a, b)]`: (median seconds or None, episodes) from event a to event b;
    `misses[name]` for MISSES over the episodes in the map and never confirmed (`unconfirmed`),
    and `several`: how many of those failed more than one rule at their closest detection."""
    rows = []
    for key, members in _groups(records, by):
        happened = [events(r) for r in members]
        traced = [e for r, e in zip(members, happened) if "trace" in r]
        latency = {}
        for a, b in LATENCIES:
            gaps = [e[b] - e[a] for e in happened if e[a] is not None and e[b] is not None]
            latency[(a, b)] = (float(np.median(gaps)) if gaps else None, len(gaps))
        misses = dict.fromkeys(MISSES, 0)
        several = unconfirmed = 0
        for record in members:
            miss = closest_miss(record)
            if miss is None:
                continue
            unconfirmed += 1
            misses[miss.rule] += 1
            several += int(len(miss.failed) > 1)
        rows.append({**dict(zip(by, key)), "episodes": len(members), "traced": len(traced),
                     "seen": sum(e["first_pixels"] is not None for e in traced) if traced else None,
                     "in_map": sum(e["first_voxels"] is not None for e in happened),
                     "detected": sum(e["first_detection"] is not None for e in happened),
                     "confirmed": sum(e["confirmation"] is not None for e in happened),
                     "latency": latency, "unconfirmed": unconfirmed, "misses": misses, "several": several})
    return rows


def _seen(row: dict) -> str:
    if row["seen"] is None:
        return "n/a"
    if row["traced"] < row["episodes"]:
        return f"{row['seen']} (of {row['traced']} traced)"
    return str(row["seen"])


def _latency(value: tuple) -> str:
    median, n = value
    return "n/a" if median is None else f"{median:.1f} (n={n})"


def perception_text(records: list[dict]) -> list[str]:
    """The report's perception section (markdown lines): the definitions and two tables."""
    rows = perception_rows(records)
    names = {"first_pixels": "pixels", "first_voxels": "voxels", "first_detection": "detection",
             "confirmation": "confirmation"}
    lines = ["", "## Perception trace", "",
             "Where the target was lost, per method and map (vista.explore.trace). An episode's target is "
             "*seen* when a camera frame holds at least `trace.min_pixels` pixels of its class's label, *in map* "
             "when an occupied voxel's centre lies within one voxel of an instance's footprint (above the floor's "
             "two voxel layers), *detected* when a detection's centroid lies within the success radius of an "
             "instance, *confirmed* when such a detection passes the stopping rule. Latencies: the median time "
             "(s) from one stage to the next over the episodes that reached both (negative when the later stage "
             "came first: a correct detection need not hold the target's voxels). Results written before the "
             "trace (schema vista.explore/1) have no camera-frame trace: n/a.", ""]
    lines.append(markdown_table(
        ["map", "method", "episodes", "seen", "in map", "detected", "confirmed",
         *[f"{names[a]} → {names[b]} s" for a, b in LATENCIES]],
        [[r["map"], r["method"], r["episodes"], _seen(r), r["in_map"], r["detected"], r["confirmed"],
          *[_latency(r["latency"][pair]) for pair in LATENCIES]] for r in rows]))
    lines += ["", "In map but never confirmed, by the closest miss: *never detected* when no detection within the "
              "success radius ever formed; otherwise, of every such detection of every replan, the one whose rule "
              "shortfalls (vista.plan.rule_shortfalls: per rule (required - value) / (required - least), 0 when "
              "it passes, 1 at the least a detection can be: relevance at detect.threshold, one voxel, no view "
              "sector) sum lowest, the earliest among equals, counted under its failed rule of largest shortfall "
              "(ties in the order relevance, voxels, view sectors, observed). The rules: mean relevance >= "
              "detect.confirm_relevance (*relevance*), >= detect.min_voxels voxels (*voxels*), seen from >= "
              "detect.min_view_bins azimuth sectors (*view sectors*), and the relevance the camera observed in its "
              "voxels >= detect.confirm_observed (*observed*; judged only in records that hold it, schema "
              "vista.explore/3). The height band (detect_band) is no rule: "
              "it keeps voxels out of clusters, so no detection can fail it. *Several* counts the episodes whose "
              "closest detection failed more than one rule.", ""]
    lines.append(markdown_table(
        ["map", "method", "in map, never confirmed", "never detected", "relevance", "voxels", "view sectors",
         "observed", "several"],
        [[r["map"], r["method"], r["unconfirmed"], *[r["misses"][name] for name in MISSES], r["several"]]
         for r in rows]))
    return lines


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
    from vista.study.explore.plots import plot_success_rates

    everything = collect_episodes(root)
    out = pathlib.Path(out or root)
    out.mkdir(parents=True, exist_ok=True)
    rungs = {perception_of(r) for r in everything}
    # The method tables are of the learned map; the oracle rungs have a table of their own.
    records = [r for r in everything if perception_of(r) == "learned"] if "learned" in rungs else everything
    shown = "learned" if "learned" in rungs else ", ".join(sorted(rungs, key=lambda m: _rank(m, PERCEPTIONS)))
    main_rows = summary_rows(records, ("map", "method"), level)
    lines = [f"# Object search: {len(everything)} episodes under {root}", "",
             f"Per method and map ({len(records)} episodes, perception: {shown}); SR with its "
             f"{int(round(100 * level))} % Wilson interval, TTR (s) over successes, "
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
    queries = defaultdict(set)
    for record in records:
        queries[record["target"]].add(record["query"])
    if any(len(texts) > 1 for texts in queries.values()):
        # Paraphrases pool with the plain query in the tables above; here each query apart.
        query_rows = summary_rows(records, ("map", "target", "query", "method"), level)
        lines += ["", "Per query (a target searched under several queries: each query apart):", ""]
        lines.append(markdown_table(
            ["map", "target", "query", "method", "episodes", "SR %", "TTR s", "wrong detections"],
            [[r["map"], r["target"], r["query"], r["method"], r["episodes"], _sr(r), _ttr(r), r["wrong_detections"]]
             for r in query_rows]))
    paired = paired_outcomes(records, treatment)
    if paired:
        lines += ["", f"{treatment} against each baseline on the same episodes (b: only {treatment} succeeded, "
                  "c: only the baseline; exact McNemar p):", ""]
        lines.append(markdown_table(
            ["map", "baseline", "pairs", "b", "c", "p"],
            [[r["map"], r["baseline"], r["pairs"], r["treatment_only"], r["baseline_only"],
              "n/a" if r["p"] is None else f"{r['p']:.3g}"] for r in paired]))
    if len(rungs) > 1:
        rung_rows = summary_rows(everything, ("perception", "map", "method"), level)
        lines += ["", "Per perception rung (`perception`: the learned map, then oracle semantics on the learned "
                  "splat, then the simulator's map; the gap between rungs is what each perception stage loses):", ""]
        lines.append(markdown_table(
            ["perception", "map", "method", "episodes", "SR %", "TTR s", "SPL %", "wrong detections", "timeouts"],
            [[r["perception"], r["map"], r["method"], r["episodes"], _sr(r), _ttr(r), _spl(r), r["wrong_detections"],
              r["timeouts"]] for r in rung_rows]))
    lines += perception_text(records)
    codes = sorted({short(r["_code"]) for r in everything})
    devices = sorted({r["device"] for r in everything})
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
