"""Aggregate NBV results: mean +- std over seeds, and paired differences that say when a lead is real.

    from vista.study.nbv.report import write_report
    text = write_report("outputs/nbv/sweep")  # writes report.md and report_psnr.png there

Reads every results.json under the folder (any depth; current and legacy schemas), keeps the
complete trials and reports, per scene and method, the final evaluation (after the last round):
PSNR, SSIM, LPIPS (when every seed has it), selection time per round and the untimed warm-up, as
mean +- std (population std) over seeds, with the code the rows came from ("legacy" for files
written before results recorded it). Then, per scene, the paired difference (same seed) of the
treatment method (VISTA) against each baseline in final PSNR and SSIM, with a 95 % interval
(Student's t over seeds by default; see `vista.study.stats`): "leads" only where the interval
lies above zero, "behind" where below, "tie" where it spans zero, "n/a" with fewer than 2 pairs.

Decisions:
- A (scene, method, seed) trial found in several files counts once: the file modified last wins.
- Trials of one scene and method with different evaluation schedules are not averaged: error.
- Methods appear in the order of the results files' method lists (the config's order).
"""

from __future__ import annotations

import pathlib
from collections import defaultdict

import numpy as np

from vista.study.collect import collect_trials
from vista.study.nbv.results import validate_results
from vista.study.plots import mean_curves
from vista.study.provenance import short
from vista.study.results import write_text
from vista.study.stats import mean_std, paired_difference
from vista.study.tables import interval, markdown_table, pm

METRICS = (("psnr", "PSNR (dB)", 2), ("ssim", "SSIM", 4))


def collect(root: str | pathlib.Path) -> dict[tuple[str, str], dict[int, dict]]:
    """{(scene, method): {seed: trial}} of the complete trials under `root`."""
    flat = collect_trials(root, validate=validate_results, key=lambda t: (t["scene"], t["method"], t["seed"]))
    trials: dict[tuple[str, str], dict[int, dict]] = defaultdict(dict)
    for (scene, method, seed), trial in flat.items():
        trials[(scene, method)][seed] = trial
    if not trials:
        raise ValueError(f"dir: no complete trial under {str(root)!r}")
    return dict(trials)


def method_order(trials: dict) -> list[str]:
    order: list[str] = []
    for by_seed in trials.values():
        for trial in by_seed.values():
            if trial["method"] not in order:
                order.append(trial["method"])
    return order


def _sorted(trials: dict) -> list[tuple]:
    order = {m: i for i, m in enumerate(method_order(trials))}
    return sorted(trials.items(), key=lambda kv: (kv[0][0], order[kv[0][1]]))


def summarize(trials: dict[tuple[str, str], dict[int, dict]]) -> list[dict]:
    """One row per (scene, method): final metrics and selection time, mean and std over seeds."""
    rows = []
    for (scene, method), by_seed in _sorted(trials):
        schedules = {tuple(ev["iteration"] for ev in t["evaluations"]): t["_file"] for t in by_seed.values()}
        if len(schedules) > 1:
            raise ValueError(f"{scene}/{method}: trials with different evaluation schedules: {sorted(schedules.values())}")
        finals = [t["evaluations"][-1] for t in by_seed.values()]
        per_round = [np.mean([r["selection_seconds"] for r in t["rounds"]]) if t["rounds"] else 0.0 for t in by_seed.values()]
        warm = [t.get("warmup_seconds") for t in by_seed.values()]
        lpips = [f["lpips"] for f in finals]
        rows.append({
            "scene": scene,
            "method": method,
            "seeds": sorted(by_seed),
            "views": finals[0]["num_views"],
            "iteration": finals[0]["iteration"],
            "psnr": mean_std(f["psnr"] for f in finals),
            "ssim": mean_std(f["ssim"] for f in finals),
            "lpips": mean_std(lpips) if all(v is not None for v in lpips) else None,
            "selection_seconds": mean_std(per_round),
            "warmup_seconds": mean_std(warm) if all(w is not None for w in warm) else None,
            "code": sorted({short(t["_code"]) for t in by_seed.values()}),
        })
    return rows


def paired(trials: dict, treatment: str = "vista", *, method: str = "t", level: float = 0.95) -> list[dict]:
    """Per scene and baseline: the paired (same seed) difference treatment - baseline of the final
    PSNR and SSIM, each a `vista.study.stats.PairedDifference` (None when no seed is shared)."""
    rows = []
    scenes = sorted({scene for scene, _ in trials})
    for scene in scenes:
        ours = trials.get((scene, treatment))
        if ours is None:
            continue
        for other in method_order(trials):
            theirs = trials.get((scene, other))
            if other == treatment or theirs is None:
                continue
            row = {"scene": scene, "baseline": other}
            for metric, _, _ in METRICS:
                row[metric] = paired_difference({s: t["evaluations"][-1][metric] for s, t in ours.items()},
                                                {s: t["evaluations"][-1][metric] for s, t in theirs.items()}, method=method, level=level)
            rows.append(row)
    return rows


def summary_table(rows: list[dict]) -> str:
    body = [[r["scene"], r["method"], len(r["seeds"]), r["views"], r["iteration"], pm(r["psnr"], 2), pm(r["ssim"], 4),
             pm(r["lpips"], 4), pm(r["selection_seconds"], 3), pm(r["warmup_seconds"], 2), ", ".join(r["code"])] for r in rows]
    return markdown_table(["scene", "method", "seeds", "views", "iteration", "PSNR", "SSIM", "LPIPS", "selection s / round",
                           "warm-up s", "code"], body)


def paired_table(rows: list[dict], treatment: str, level: float) -> str:
    def seeds(row):
        shared = [d for d in (row["psnr"], row["ssim"]) if d is not None]
        return shared[0].n if shared else 0

    body = []
    for r in rows:
        cells = [r["scene"], r["baseline"], seeds(r)]
        for metric, _, digits in METRICS:
            d = r[metric]
            cells += [interval(d, digits), "n/a" if d is None else d.verdict]
        body.append(cells)
    pct = f"{100 * level:g} %"
    return markdown_table(["scene", f"{treatment} vs", "paired seeds", f"Δ PSNR dB [{pct}]", "PSNR", f"Δ SSIM [{pct}]", "SSIM"], body)


def plot(trials: dict, path: pathlib.Path) -> None:
    """Test PSNR against iterations, one panel per scene, mean over seeds +- 1 std."""
    panels: dict[str, dict] = defaultdict(dict)
    for (scene, method), by_seed in _sorted(trials):
        its = [ev["iteration"] for ev in next(iter(by_seed.values()))["evaluations"]]
        panels[scene][method] = (its, [[ev["psnr"] for ev in t["evaluations"]] for t in by_seed.values()])
    mean_curves(dict(panels), path, xlabel="training iteration", ylabel="test PSNR (dB)")


def write_report(root: str | pathlib.Path, out: str | pathlib.Path | None = None, *, treatment: str = "vista",
           interval_method: str = "t", level: float = 0.95) -> str:
    """Write report.md and report_psnr.png into `out` (default `root`); returns the report's text."""
    trials = collect(root)
    out = pathlib.Path(out or root)
    out.mkdir(parents=True, exist_ok=True)
    devices = sorted({str(t.get("_device")) for s in trials.values() for t in s.values()})
    text = (f"Mean ± std over seeds (population std); final evaluation after the last round. Devices: {', '.join(devices)}. "
            "Code: the commit each row's results came from (`legacy`: written before results recorded it).\n\n"
            f"{summary_table(summarize(trials))}")
    pairs = paired(trials, treatment, method=interval_method, level=level)
    if pairs:
        how = "Student's t over seeds" if interval_method == "t" else "percentile bootstrap over seeds"
        text += (f"\n\n## Paired differences: {treatment} − baseline, same seed\n\n"
                 f"Final PSNR and SSIM; {100 * level:g} % interval ({how}). \"leads\": the interval lies above 0; "
                 "\"behind\": below 0; \"tie\": it spans 0; \"n/a\": fewer than 2 paired seeds.\n\n"
                 f"{paired_table(pairs, treatment, level)}")
    write_text(out / "report.md", f"# Next-best-view study\n\n{text}\n\n![PSNR](report_psnr.png)\n")
    plot(trials, out / "report_psnr.png")
    return text
