"""experiments.report / vista.study.nbv.report: mean +- std and paired intervals against numpy, legacy files, errors."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from vista.study.nbv import report as nbv_report  # the module (the function is write_report)
from vista.study.nbv.results import SCHEMA

REPO = pathlib.Path(__file__).resolve().parents[1]
CODE = {"version": "0.1.0", "commit": "abcdef0123456789", "dirty": False, "source": "1" * 64}
T_975_2 = 4.302652729911275  # Student's t quantile, 0.975, 2 degrees of freedom (tables)


def _doc(seed: int, scene: str, finals: dict[str, tuple[float, float, float | None, float]], legacy: bool = False) -> dict:
    trials = []
    for method, (psnr, ssim, lpips, seconds) in finals.items():
        evs = [
            {"round": 0, "num_views": 2, "iteration": 10, "psnr": psnr - 1.0, "ssim": ssim / 2, "lpips": lpips, "lpips_reason": None if lpips is not None else "no weights", "selection_seconds": 0.0, "train_seconds": 1.0, "num_gaussians": 10, "selected": []},
            {"round": 1, "num_views": 4, "iteration": 20, "psnr": psnr, "ssim": ssim, "lpips": lpips, "lpips_reason": None if lpips is not None else "no weights", "selection_seconds": seconds, "train_seconds": 2.0, "num_gaussians": 12, "selected": [5, 6]},
        ]
        trial = {"scene": scene, "method": method, "seed": seed, "initial_views": [0, 1], "initial_names": ["a", "b"],
                 "rounds": [{"round": 1, "selected": [5, 6], "selected_names": ["f", "g"], "selection_seconds": seconds}],
                 "evaluations": evs, "complete": True}
        trial.update({"scorer": {}} if legacy else {"params": {}, "warmup_seconds": 0.5})
        if not legacy:
            trial["rounds"][0]["coverage"] = {"test_pixels": 100, "unobserved_pixels": 40, "covered_pixels": 10,
                                              "unobserved_share": 0.4, "covered_share": 0.25}
        trials.append(trial)
    doc = {"schema": "vista.nbv/1" if legacy else SCHEMA, "scene": scene, "seed": seed, "device": "cpu", "protocol": {},
           "methods": list(finals), "complete": True, "trials": trials}
    if not legacy:
        doc["code"] = CODE
    return doc


def _write(root: pathlib.Path, name: str, doc: dict) -> None:
    (root / name).mkdir(parents=True, exist_ok=True)
    (root / name / "results.json").write_text(json.dumps(doc))


VALUES = {
    0: {"vista": (20.0, 0.7, 0.3, 0.1), "fisherrf": (19.0, 0.6, None, 0.5)},
    1: {"vista": (22.0, 0.8, 0.2, 0.3), "fisherrf": (18.0, 0.5, None, 0.7)},
    2: {"vista": (21.0, 0.9, 0.1, 0.2), "fisherrf": (20.5, 0.65, None, 0.6)},
}


def test_report_aggregates_seeds_and_pairs_them(tmp_path):
    for seed, finals in VALUES.items():
        _write(tmp_path, f"s{seed}", _doc(seed, "sim_x", finals, legacy=seed == 2))
    trials = nbv_report.collect(tmp_path)
    rows = nbv_report.summarize(trials)
    by_method = {r["method"]: r for r in rows}
    assert [r["method"] for r in rows] == ["vista", "fisherrf"]  # the files' method order
    vista = by_method["vista"]
    assert vista["seeds"] == [0, 1, 2] and vista["code"] == ["abcdef0", "legacy"]
    np.testing.assert_allclose(vista["psnr"], (np.mean([20, 22, 21]), np.std([20, 22, 21])))
    np.testing.assert_allclose(vista["lpips"], (np.mean([0.3, 0.2, 0.1]), np.std([0.3, 0.2, 0.1])))
    np.testing.assert_allclose(vista["selection_seconds"], (0.2, np.std([0.1, 0.3, 0.2])))
    assert vista["warmup_seconds"] is None  # the legacy file has none
    assert by_method["fisherrf"]["lpips"] is None
    # Paired differences of the same seeds against a hand computation.
    (pair,) = nbv_report.paired(trials)
    diffs = np.array([20 - 19, 22 - 18, 21 - 20.5])
    half = T_975_2 * diffs.std(ddof=1) / np.sqrt(3)
    assert pair["baseline"] == "fisherrf" and pair["psnr"].seeds == (0, 1, 2)
    np.testing.assert_allclose([pair["psnr"].mean, pair["psnr"].low, pair["psnr"].high], [diffs.mean(), diffs.mean() - half, diffs.mean() + half])
    assert pair["psnr"].verdict == "tie"  # +1.83 dB, but the interval spans 0 with three seeds
    ssim = np.array([0.1, 0.3, 0.25])
    assert pair["ssim"].verdict == ("leads" if ssim.mean() - T_975_2 * ssim.std(ddof=1) / np.sqrt(3) > 0 else "tie")
    text = nbv_report.write_report(tmp_path)
    assert "| sim_x | vista | 3 | 4 | 20 | 21.00 ± 0.82 |" in text and "abcdef0, legacy" in text
    assert f"| sim_x | fisherrf | 3 | {diffs.mean():+.2f} [{diffs.mean() - half:+.2f}, {diffs.mean() + half:+.2f}] | tie |" in text
    assert (tmp_path / "report.md").is_file() and (tmp_path / "report_psnr.png").stat().st_size > 0


def test_a_lead_needs_an_interval_above_zero(tmp_path):
    # Consistent differences of about +2 dB on every seed: the interval excludes 0.
    for seed, (ours, theirs) in enumerate([(22.0, 20.1), (23.0, 20.9), (21.5, 19.6)]):
        _write(tmp_path, f"s{seed}", _doc(seed, "sim_y", {"vista": (ours, 0.8, None, 0.1), "uniform": (theirs, 0.9, None, 0.0)}))
    (pair,) = nbv_report.paired(nbv_report.collect(tmp_path))
    assert pair["psnr"].verdict == "leads" and pair["psnr"].low > 0
    assert pair["ssim"].verdict == "behind" and pair["ssim"].high < 0
    only_one = nbv_report.paired(nbv_report.collect(tmp_path / "s0"))
    assert only_one[0]["psnr"].verdict == "n/a"  # one seed: no interval


def test_report_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        nbv_report.collect(tmp_path / "missing")
    with pytest.raises(FileNotFoundError, match="no results.json"):
        nbv_report.collect(tmp_path)
    doc = _doc(0, "sim_x", {"vista": (20.0, 0.7, 0.3, 0.1)})
    doc["trials"][0]["evaluations"][0].pop("iteration")
    _write(tmp_path, "a", doc)
    with pytest.raises(ValueError, match="missing 'iteration'"):
        nbv_report.collect(tmp_path)


def test_report_entry_point_takes_a_folder_and_prints_its_config(tmp_path):
    _write(tmp_path, "s0", _doc(0, "sim_x", VALUES[0]))
    # From an empty working directory (PYTHONPATH: this checkout's code), which must stay empty:
    # Hydra writes nothing of its own (no .hydra/, no report.log from its default file handler).
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    env = {"PATH": f"{pathlib.Path(sys.executable).parent}:/usr/bin:/bin", "HOME": str(tmp_path), "PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, "-m", "experiments.report", str(tmp_path), "interval=bootstrap"], capture_output=True,
                          text=True, cwd=cwd, env=env)
    assert done.returncode == 0, done.stderr
    assert "percentile bootstrap" in done.stdout and (tmp_path / "report.md").is_file()
    assert list(cwd.iterdir()) == [] and not list(tmp_path.glob("*.log"))
    helped = subprocess.run([sys.executable, "-m", "experiments.report", "--help"], capture_output=True, text=True, cwd=REPO, env=env)
    assert helped.returncode == 0 and "treatment: vista" in helped.stdout


def test_collect_sweep_merges_archive(tmp_path):
    """experiments/collect_sweep.sh: returned jobs replace the folder's copies, the rest stay."""
    import tarfile

    dest = tmp_path / "sweep"
    for job, psnr in (("job-a", 20.0), ("job-b", 24.0)):
        _write(dest, job, _doc(0 if job == "job-a" else 1, "sim_x", {"vista": (psnr, 0.7, None, 0.1)}, legacy=True))
    (dest / "jobs.txt").write_text("job-a rc=0 7 s\njob-b rc=0 7 s\n")
    back = tmp_path / "back"
    _write(back, "job-a", _doc(0, "sim_x", {"vista": (22.0, 0.7, None, 0.1)}))
    (back / "job-a" / "config.yaml").write_text("seed: 0\n")
    (back / "logs").mkdir()
    (back / "logs" / "jobs.txt").write_text("job-a rc=0 99 s\n")
    archive = tmp_path / "nbv.tar.gz"
    with tarfile.open(archive, "w:gz") as tar:
        tar.add(back, arcname=".")
    script = REPO / "experiments" / "collect_sweep.sh"
    env = {"PATH": f"{pathlib.Path(sys.executable).parent}:/usr/bin:/bin", "HOME": str(tmp_path)}
    done = subprocess.run(["bash", str(script), str(archive), str(dest)], capture_output=True, text=True, env=env, cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert "collected 1 jobs" in done.stdout
    assert (dest / "job-a" / "config.yaml").read_text() == "seed: 0\n"
    assert (dest / "jobs.txt").read_text().endswith("job-a rc=0 99 s\n")
    # mean of the merged job-a (22, current code) and the kept job-b (24, legacy)
    assert "| sim_x | vista | 2 | 4 | 20 | 23.00 ± 1.00 |" in (dest / "report.md").read_text()
    missing = subprocess.run(["bash", str(script), str(tmp_path / "none.tar.gz"), str(dest)], capture_output=True, text=True, env=env)
    assert missing.returncode == 2 and "ARCHIVE" in missing.stderr


def _table_rows(text: str, first_header: str) -> list[dict[str, str]]:
    """The rows of the markdown table whose header starts with `first_header`, by column name."""
    lines = text.splitlines()
    cells = lambda line: [cell.strip() for cell in line.strip().strip("|").split("|")]  # noqa: E731
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_header} |"))
    header = cells(lines[start])
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append(dict(zip(header, cells(line))))
    return rows


def test_committed_sweeps_still_report(tmp_path):
    # The results committed under docs/ (legacy and current) aggregate, and every scene's summary
    # table has a VISTA row with seeds and a PSNR mean ± std.
    folders = [f for f in sorted((REPO / "docs").glob("nbv_*")) if f.is_dir() and list(f.rglob("results.json"))]
    assert folders
    for folder in folders:
        text = nbv_report.write_report(folder, tmp_path / folder.name)
        rows = _table_rows(text, "scene | method")
        vista = [row for row in rows if row["method"] == "vista"]
        assert vista, f"{folder.name}: no vista row in the summary table"
        assert {row["scene"] for row in vista} == {row["scene"] for row in rows}, folder.name
        for row in vista:
            assert int(row["seeds"]) >= 1, (folder.name, row)
            mean, std = (float(x) for x in row["PSNR"].split(" ± "))
            assert 5.0 < mean < 60.0 and std >= 0.0, (folder.name, row)
