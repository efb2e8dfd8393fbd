"""The sweep report: SR with Wilson intervals, TTR, SPL, failure counts, pairing, duplicates, plots."""

from __future__ import annotations

import pytest

from tests import explore_helpers as H
from vista.explore.report import collect_episodes, paired_outcomes, summary_rows, write_report
from vista.metrics import wilson_interval


def _sweep(root):
    """Six episodes per method on the easy map (seeds 0-5), hand-worked outcomes."""
    # vista: 4 successes (TTR 10, 20, 30, 40; SPL 1, 0.5, 0.5, 0.25), a collision and a wrong detection.
    vista = [(True, 10.0, 3.0, 3.0), (True, 20.0, 6.0, 3.0), (True, 30.0, 6.0, 3.0), (True, 40.0, 12.0, 3.0),
             ("collision", 12.0, 2.0, 3.0), ("wrong_detection", 25.0, 4.0, 3.0)]
    # semantic: 1 success (seed 0, TTR 15, SPL 0.6), 5 timeouts.
    semantic = [(True, 15.0, 5.0, 3.0)] + [("timeout", 40.0, 8.0, 3.0)] * 5
    for method, outcomes in (("vista", vista), ("semantic", semantic)):
        for seed, (outcome, time, path, shortest) in enumerate(outcomes):
            fields = dict(method=method, seed=seed, path_length=path, shortest_path=shortest,
                          scene={"seed": seed})
            if outcome is True:
                fields.update(success=True, ttr=time, end_time=time, spl=shortest / max(path, shortest))
            else:
                fields.update(failure=outcome, end_time=time)
                if outcome == "wrong_detection":
                    fields["detections"] = [H.detection(correct=False, distance=3.0)]
            H.write_record(root / f"seed{seed}" / method, H.record(**fields))


def test_summary_rows_hand_worked(tmp_path):
    _sweep(tmp_path)
    rows = {r["method"]: r for r in summary_rows(collect_episodes(tmp_path))}
    v, s = rows["vista"], rows["semantic"]
    assert (v["episodes"], v["successes"]) == (6, 4)
    assert (v["sr"], v["sr_low"], v["sr_high"]) == pytest.approx(wilson_interval(4, 6))
    assert v["ttr"] == pytest.approx((25.0, 11.180339887))  # mean, population std of 10, 20, 30, 40
    assert v["spl"][0] == pytest.approx((1 + 0.5 + 0.5 + 0.25) / 6)
    assert (v["collisions"], v["wrong_detections"], v["timeouts"]) == (1, 1, 0)
    assert (s["successes"], s["timeouts"]) == (1, 5) and s["ttr"] == pytest.approx((15.0, 0.0))
    assert s["spl"][0] == pytest.approx(0.6 / 6)


def test_paired_mcnemar(tmp_path):
    _sweep(tmp_path)
    (row,) = paired_outcomes(collect_episodes(tmp_path), "vista")
    # Seed 0: both succeed; seeds 1-3: only vista; seeds 4, 5: neither. b = 3, c = 0:
    # exact two-sided p = 2 * 0.5^3 = 0.25.
    assert (row["pairs"], row["treatment_only"], row["baseline_only"]) == (6, 3, 0)
    assert row["p"] == pytest.approx(0.25)


def test_report_text_and_plot(tmp_path):
    _sweep(tmp_path)
    text = write_report(tmp_path)
    assert "| easy | vista | 6 | 66.7 [30.0, 90.3] | 25.0 ± 11.2 (n=4) | 37.5 ± 34.6 | 1 | 1 | 0 |" in text
    assert "| easy | semantic | 6 | 16.7 [3.0, 56.4] |" in text
    assert text.index("| easy | vista |") < text.index("| easy | semantic |")  # the paper's method order
    assert (tmp_path / "report.md").read_text() == text
    assert (tmp_path / "sr.png").stat().st_size > 1000


def test_duplicates_count_once_and_bad_files_are_errors(tmp_path, capsys):
    rec = H.record(method="vista")
    H.write_record(tmp_path / "a", rec)
    H.write_record(tmp_path / "b", rec)
    assert len(collect_episodes(tmp_path)) == 1
    assert "using the latter" in capsys.readouterr().err
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "results.json").write_text("{broken")
    with pytest.raises(ValueError, match="not valid JSON"):
        collect_episodes(tmp_path)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        collect_episodes(tmp_path / "a" / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no results.json"):
        collect_episodes(tmp_path / "empty")
