"""experiments.report: mean +- std over seeds against numpy, files, errors."""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

from experiments import nbv, report


def _doc(seed: int, scene: str, finals: dict[str, tuple[float, float, float | None, float]]) -> dict:
    trials = []
    for method, (psnr, ssim, lpips, seconds) in finals.items():
        evs = [
            {"round": 0, "num_views": 2, "iteration": 10, "psnr": psnr - 1.0, "ssim": ssim / 2, "lpips": lpips, "lpips_reason": None if lpips is not None else "no weights", "selection_seconds": 0.0, "train_seconds": 1.0, "num_gaussians": 10, "selected": []},
            {"round": 1, "num_views": 4, "iteration": 20, "psnr": psnr, "ssim": ssim, "lpips": lpips, "lpips_reason": None if lpips is not None else "no weights", "selection_seconds": seconds, "train_seconds": 2.0, "num_gaussians": 12, "selected": [5, 6]},
        ]
        trials.append({"scene": scene, "method": method, "seed": seed, "initial_views": [0, 1], "initial_names": ["a", "b"],
                       "rounds": [{"round": 1, "selected": [5, 6], "selected_names": ["f", "g"], "selection_seconds": seconds}],
                       "evaluations": evs, "complete": True})
    return {"schema": nbv.SCHEMA, "scene": scene, "seed": seed, "device": "cpu", "protocol": {}, "methods": list(finals), "complete": True, "trials": trials}


def test_report_aggregates_seeds(tmp_path):
    values = {
        0: {"vista": (20.0, 0.7, 0.3, 0.1), "fisherrf": (19.0, 0.6, None, 0.5)},
        1: {"vista": (22.0, 0.8, 0.2, 0.3), "fisherrf": (18.0, 0.5, None, 0.7)},
        2: {"vista": (21.0, 0.9, 0.1, 0.2)},
    }
    for seed, finals in values.items():
        folder = tmp_path / f"s{seed}"
        folder.mkdir()
        (folder / "results.json").write_text(json.dumps(_doc(seed, "sim_x", finals)))
    rows = report.summarize(report.collect(tmp_path))
    by_method = {r["method"]: r for r in rows}
    assert [r["method"] for r in rows] == ["vista", "fisherrf"]  # the project's method order
    vista = by_method["vista"]
    assert vista["seeds"] == [0, 1, 2]
    np.testing.assert_allclose(vista["psnr"], (np.mean([20, 22, 21]), np.std([20, 22, 21])))
    np.testing.assert_allclose(vista["lpips"], (np.mean([0.3, 0.2, 0.1]), np.std([0.3, 0.2, 0.1])))
    np.testing.assert_allclose(vista["selection_seconds"], (0.2, np.std([0.1, 0.3, 0.2])))
    assert by_method["fisherrf"]["lpips"] is None and by_method["fisherrf"]["seeds"] == [0, 1]
    text = report.report(tmp_path)
    assert "| sim_x | vista | 3 | 4 | 20 | 21.00 ± 0.82 |" in text
    assert (tmp_path / "report.md").is_file() and (tmp_path / "report_psnr.png").stat().st_size > 0


def test_report_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        report.collect(tmp_path / "missing")
    with pytest.raises(FileNotFoundError, match="no results.json"):
        report.collect(tmp_path)
    doc = _doc(0, "sim_x", {"vista": (20.0, 0.7, 0.3, 0.1)})
    doc["trials"][0]["evaluations"][0].pop("iteration")
    (tmp_path / "results.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="missing 'iteration'"):
        report.collect(tmp_path)


def test_collect_sweep_merges_archive(tmp_path):
    """experiments/collect_sweep.sh: returned jobs replace the folder's copies, the rest stay."""
    import subprocess
    import sys
    import tarfile

    dest = tmp_path / "sweep"
    for job, psnr in (("job-a", 20.0), ("job-b", 24.0)):
        (dest / job).mkdir(parents=True)
        (dest / job / "results.json").write_text(json.dumps(_doc(0 if job == "job-a" else 1, "sim_x",
                                                                  {"vista": (psnr, 0.7, None, 0.1)})))
    (dest / "jobs.txt").write_text("job-a rc=0 7 s\njob-b rc=0 7 s\n")
    back = tmp_path / "back"
    (back / "job-a").mkdir(parents=True)
    (back / "logs").mkdir()
    (back / "job-a" / "results.json").write_text(json.dumps(_doc(0, "sim_x", {"vista": (22.0, 0.7, None, 0.1)})))
    (back / "job-a" / "config.yaml").write_text("seed: 0\n")
    (back / "logs" / "jobs.txt").write_text("job-a rc=0 99 s\n")
    archive = tmp_path / "nbv.tar.gz"
    with tarfile.open(archive, "w:gz") as tar:
        tar.add(back, arcname=".")
    script = report.__file__.replace("report.py", "collect_sweep.sh")
    env = {"PATH": f"{pathlib.Path(sys.executable).parent}:/usr/bin:/bin"}
    done = subprocess.run(["bash", script, str(archive), str(dest)], capture_output=True, text=True, env=env,
                          cwd=pathlib.Path(report.__file__).parents[1])
    assert done.returncode == 0, done.stderr
    assert "collected 1 jobs" in done.stdout
    assert (dest / "job-a" / "config.yaml").read_text() == "seed: 0\n"
    assert (dest / "jobs.txt").read_text().endswith("job-a rc=0 99 s\n")
    # mean of the merged job-a (22) and the kept job-b (24), as experiments.report writes it
    assert "| sim_x | vista | 2 | 4 | 20 | 23.00 ± 1.00 |" in (dest / "report.md").read_text()
    missing = subprocess.run(["bash", script, str(tmp_path / "none.tar.gz"), str(dest)], capture_output=True,
                             text=True, env=env)
    assert missing.returncode == 2 and "ARCHIVE" in missing.stderr
