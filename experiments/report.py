"""Aggregate next-best-view results: mean +- std over seeds per scene and method.

    python -m experiments.report outputs/nbv/sweep            # writes report.md, report_psnr.png
    python -m experiments.report DIR --out somewhere/

Reads every results.json under DIR (any depth) written by `experiments.nbv`, keeps the complete
trials, and reports for each scene and method the final evaluation (after the last round):
PSNR, SSIM, LPIPS (when every seed has it) and the selection time per round, as mean +- std
(population std, ddof=0) over seeds. The plot shows test PSNR against training iterations, one
panel per scene, mean over seeds with a +-1 std band.

Decisions:
- A (scene, method, seed) trial found in several files (e.g. a single run and a sweep) counts
  once: the file modified last wins, and a note is printed.
- Trials of one scene and method whose protocols differ (different iteration schedule) are not
  averaged together: that is an error naming both files.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
from collections import defaultdict

import numpy as np

from experiments.nbv import METHODS, validate_results


def collect(root: str | pathlib.Path) -> dict[tuple[str, str], dict[int, dict]]:
    """{(scene, method): {seed: trial}} of the complete trials under `root`."""
    root = pathlib.Path(root)
    if not root.exists():
        raise FileNotFoundError(f"DIR: {str(root)!r} does not exist")
    files = sorted(root.rglob("results.json"), key=lambda p: p.stat().st_mtime)
    if not files:
        raise FileNotFoundError(f"DIR: no results.json under {str(root)!r} (run python -m experiments.nbv first)")
    trials: dict[tuple[str, str], dict[int, dict]] = defaultdict(dict)
    for path in files:
        data = json.loads(path.read_text())
        validate_results(data)
        for trial in data["trials"]:
            if not trial["complete"]:
                continue
            key = (trial["scene"], trial["method"])
            trial = dict(trial, _file=str(path))
            old = trials[key].get(trial["seed"])
            if old is not None:
                print(f"note: {key} seed {trial['seed']} in {old['_file']} and {path}; using the latter", file=sys.stderr)
            trials[key][trial["seed"]] = trial
    return dict(trials)


def _stats(values: list[float]) -> tuple[float, float]:
    arr = np.asarray(values, dtype=np.float64)
    return float(arr.mean()), float(arr.std())


def summarize(trials: dict[tuple[str, str], dict[int, dict]]) -> list[dict]:
    """One row per (scene, method): final PSNR / SSIM / LPIPS and selection s per round, mean and std."""
    rows = []
    order = {m: i for i, m in enumerate(METHODS)}
    for (scene, method), by_seed in sorted(trials.items(), key=lambda kv: (kv[0][0], order.get(kv[0][1], 99))):
        schedules = {tuple(ev["iteration"] for ev in t["evaluations"]): t["_file"] for t in by_seed.values()}
        if len(schedules) > 1:
            raise ValueError(f"{scene}/{method}: trials with different evaluation schedules: {sorted(schedules.values())}")
        finals = [t["evaluations"][-1] for t in by_seed.values()]
        per_round = [np.mean([r["selection_seconds"] for r in t["rounds"]]) if t["rounds"] else 0.0 for t in by_seed.values()]
        lpips = [f["lpips"] for f in finals]
        row = {
            "scene": scene,
            "method": method,
            "seeds": sorted(by_seed),
            "views": finals[0]["num_views"],
            "iteration": finals[0]["iteration"],
            "psnr": _stats([f["psnr"] for f in finals]),
            "ssim": _stats([f["ssim"] for f in finals]),
            "lpips": _stats(lpips) if all(v is not None for v in lpips) else None,
            "selection_seconds": _stats(per_round),
        }
        rows.append(row)
    return rows


def table(rows: list[dict]) -> str:
    def pm(value, digits):
        return "n/a" if value is None else f"{value[0]:.{digits}f} ± {value[1]:.{digits}f}"

    lines = [
        "| scene | method | seeds | views | iteration | PSNR | SSIM | LPIPS | selection s / round |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scene']} | {r['method']} | {len(r['seeds'])} | {r['views']} | {r['iteration']} | {pm(r['psnr'], 2)} | "
            f"{pm(r['ssim'], 4)} | {pm(r['lpips'], 4)} | {pm(r['selection_seconds'], 3)} |"
        )
    return "\n".join(lines)


def plot(trials: dict[tuple[str, str], dict[int, dict]], path: pathlib.Path) -> None:
    # The object-oriented API renders without pyplot, so the caller's backend (a notebook's
    # inline backend, say) is left alone.
    from matplotlib.figure import Figure

    scenes = sorted({scene for scene, _ in trials})
    cols = min(3, len(scenes))
    rows = math.ceil(len(scenes) / cols)
    fig = Figure(figsize=(5 * cols, 3.6 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    order = {m: i for i, m in enumerate(METHODS)}
    for ax, scene in zip(axes.flat, scenes):
        for method in sorted({m for s, m in trials if s == scene}, key=lambda m: order.get(m, 99)):
            by_seed = trials[(scene, method)]
            its = [ev["iteration"] for ev in next(iter(by_seed.values()))["evaluations"]]
            values = np.array([[ev["psnr"] for ev in t["evaluations"]] for t in by_seed.values()])
            mean, std = values.mean(axis=0), values.std(axis=0)
            ax.plot(its, mean, marker="o", ms=3, label=f"{method} (n={len(by_seed)})")
            ax.fill_between(its, mean - std, mean + std, alpha=0.2)
        ax.set_title(scene)
        ax.set_xlabel("training iteration")
        ax.set_ylabel("test PSNR (dB)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(scenes):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def report(root: str | pathlib.Path, out: str | pathlib.Path | None = None) -> str:
    """Write report.md and report_psnr.png into `out` (default `root`); returns the table."""
    trials = collect(root)
    if not trials:
        raise ValueError(f"DIR: no complete trial under {str(root)!r}")
    out = pathlib.Path(out or root)
    out.mkdir(parents=True, exist_ok=True)
    text = table(summarize(trials))
    devices = sorted({json.loads(pathlib.Path(t["_file"]).read_text()).get("device", "?") for s in trials.values() for t in s.values()})
    body = f"# Next-best-view study\n\nMean ± std over seeds; final evaluation after the last round. Devices: {', '.join(devices)}.\n\n{text}\n\n![PSNR](report_psnr.png)\n"
    (out / "report.md").write_text(body)
    plot(trials, out / "report_psnr.png")
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", help="folder holding results.json files (a sweep directory)")
    parser.add_argument("--out", default=None, help="where to write report.md / report_psnr.png (default: DIR)")
    args = parser.parse_args(argv)
    print(report(args.dir, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
