"""The sweep report: SR with Wilson intervals, TTR, SPL, failure counts, pairing, duplicates, plots,
the perception trace (counts, latencies, closest misses; old results without a trace)."""

from __future__ import annotations

import dataclasses

import pytest

from tests import explore_helpers as H
from tests.helpers import REPO
from vista.explore.trace import NEVER_DETECTED, Miss, closest_miss, events
from vista.metrics import wilson_interval
from vista.plan import DetectConfig
from vista.study.explore.report import (
    collect_episodes,
    paired_outcomes,
    perception_rows,
    perception_text,
    summary_rows,
    write_report,
)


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


def test_paraphrases_get_a_per_query_table(tmp_path):
    _sweep(tmp_path)  # "find the ladder": vista 4 of 6, semantic 1 of 6
    assert "Per query" not in write_report(tmp_path)  # one query per target: no such table
    for seed, success in enumerate((True, False)):
        fields = dict(method="vista", seed=seed, scene={"seed": seed}, query="something to climb up",
                      path_length=3.0, shortest_path=3.0)
        fields.update(dict(success=True, ttr=12.0, end_time=12.0, spl=1.0) if success else
                      dict(failure="timeout", end_time=40.0))
        H.write_record(tmp_path / "climb" / f"seed{seed}", H.record(**fields))
    text = write_report(tmp_path)
    assert "| easy | vista | 8 | " + _sr_text(5, 8) + " |" in text  # the method table pools the queries
    assert "| easy | ladder | find the ladder | vista | 6 | " + _sr_text(4, 6) + " |" in text
    assert "| easy | ladder | something to climb up | vista | 2 | " + _sr_text(1, 2) + " | 12.0 ± 0.0 (n=1) | 0 |" in text
    assert "| easy | ladder | find the ladder | semantic | 6 | " + _sr_text(1, 6) + " |" in text


def _sr_text(successes, episodes):
    sr, low, high = wilson_interval(successes, episodes)
    return f"{100 * sr:.1f} [{100 * low:.1f}, {100 * high:.1f}]"


def test_oracle_rungs_have_their_own_table_and_stay_out_of_the_method_tables(tmp_path):
    """The same episodes on three rungs: the method tables count the learned ones, the rung table
    each rung apart, and no rung's episode replaces another's (the key holds the rung)."""
    _sweep(tmp_path)  # learned: vista 4 of 6, semantic 1 of 6
    for rung, wins in (("oracle_semantics", 5), ("oracle_map", 6)):
        for seed in range(6):
            fields = dict(method="vista", seed=seed, scene={"seed": seed}, config={"perception": rung},
                          path_length=3.0, shortest_path=3.0)
            if seed < wins:
                fields.update(success=True, ttr=8.0, end_time=8.0, spl=1.0)
            else:
                fields.update(failure="timeout", end_time=40.0)
            H.write_record(tmp_path / rung / f"seed{seed}", H.record(**fields))
    assert len(collect_episodes(tmp_path)) == 12 + 12
    text = write_report(tmp_path)
    assert "| easy | vista | 6 | 66.7 [30.0, 90.3] |" in text  # the learned rows, unchanged
    assert "perception: learned" in text
    assert "| learned | easy | vista | 6 | 66.7 [30.0, 90.3] |" in text
    assert f"| oracle_semantics | easy | vista | 6 | {100 * wilson_interval(5, 6)[0]:.1f} [" in text
    assert "| oracle_map | easy | vista | 6 | 100.0 [" in text
    assert text.index("| learned | easy | vista |") < text.index("| oracle_semantics |") < text.index("| oracle_map |")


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


RULE = DetectConfig(threshold=0.65, confirm_relevance=0.8, min_voxels=4, min_view_bins=3)
CONFIG = {"detect": dataclasses.asdict(RULE)}


def _traced(seed: int, pixels, voxels, detections=(), **fields) -> dict:
    """A traced episode (schema vista.explore/3): frames every 0.5 s with `pixels` target pixels,
    replans at 1, 2, 3, ... s with `voxels` target voxels."""
    replans = [H.replan(1.0 + i, n, index=i) for i, n in enumerate(voxels)]
    return H.record(method="vista", seed=seed, scene={"seed": seed}, config=CONFIG, trace=H.trace(pixels),
                    replans=replans, detections=list(detections), **fields)


def _legacy(seed: int, voxels, detections=()) -> dict:
    """An episode as schema vista.explore/1 wrote it: no trace, no per-replan max relevance or view
    sectors, no failed rules."""
    record = H.record(method="semantic", seed=seed, scene={"seed": seed}, config=CONFIG,
                      replans=[H.replan(1.0 + i, n, index=i) for i, n in enumerate(voxels)],
                      detections=list(detections))
    del record["trace"]
    for r in record["replans"]:
        del r["target_max_relevance"], r["target_view_sectors"]
    for d in record["detections"]:
        del d["failed"], d["observed_relevance"], d["observations"]
    return record


def _perception_sweep(root):
    """Hand-worked perception traces (events in s: pixels, voxels, detection, confirmation):
    vista seed 0: 1.0, 2.0, 3.0, 3.0 (success); seed 1: 0.5, 1.0, 4.0, - (closest miss: the 4.0 s
    detection, relevance; the wrong detection at 5.0 s, closer still, does not count); seed 2: 1.0,
    3.0, -, - (never detected); seed 3: never seen, never in the map; seed 4: 0.5, 1.0, 2.0, -
    (voxels and view sectors both 2/3 short: voxels by rule order, several rules; the 3.0 s copy
    ties and comes later). semantic, schema vista.explore/1: seed 0 in the map at 1.0, detected at
    2.0, failing the view sectors; seed 1 nothing."""
    hit = H.detection(RULE, time=3.0)
    vista = [
        _traced(0, (0, 3, 10), (0, 5, 8), [hit], success=True, ttr=3.0, end_time=3.0, found=hit),
        _traced(1, (0, 5), (2, 2, 2, 2, 2, 2), [
            H.detection(RULE, time=4.0, mean_relevance=0.7, voxel_count=10, view_bins=3),  # relevance 0.667 short
            H.detection(RULE, time=5.0, mean_relevance=0.9, voxel_count=20, view_bins=2, correct=False, distance=3.0),
            H.detection(RULE, time=6.0, mean_relevance=0.78, voxel_count=2, view_bins=1)]),  # sum 1.47
        _traced(2, (0, 0, 6), (0, 0, 4)),
        _traced(3, (1, 2, 3), (0, 0, 0)),
        _traced(4, (0, 4), (3, 3, 3), [H.detection(RULE, time=t, mean_relevance=0.85, voxel_count=2, view_bins=1)
                                       for t in (2.0, 3.0)]),
    ]
    for record in vista:
        H.write_record(root / f"seed{record['seed']}" / "vista", record)
    legacy = [_legacy(0, (3, 3), [H.detection(RULE, time=2.0, mean_relevance=0.85, voxel_count=10, view_bins=1)]),
              _legacy(1, (0, 0))]
    for record in legacy:
        H.write_record(root / f"seed{record['seed']}" / "semantic", record, schema="vista.explore/1")
    return vista, legacy


def test_closest_miss_hand_worked(tmp_path):
    vista, legacy = _perception_sweep(tmp_path)
    assert closest_miss(vista[0]) is None  # confirmed
    miss = closest_miss(vista[1])
    assert (miss.rule, miss.failed, miss.detection["time"]) == ("relevance", ("relevance",), 4.0)
    assert miss.shortfall == pytest.approx(0.1 / 0.15)
    assert closest_miss(vista[2]) == Miss(NEVER_DETECTED)
    assert closest_miss(vista[3]) is None  # never in the map
    miss = closest_miss(vista[4])
    assert (miss.rule, miss.failed, miss.detection["time"]) == ("voxels", ("voxels", "view_sectors"), 2.0)
    assert closest_miss(legacy[0]).rule == "view_sectors"  # old records: the rule recomputed from their values
    assert events(legacy[0]) == {"first_pixels": None, "first_voxels": 1.0, "first_detection": 2.0,
                                 "confirmation": None}


def test_closest_miss_of_a_detection_the_camera_did_not_see():
    """The observed rule: a detection the field scores high but the camera saw little of is a miss
    on *observed*; its shortfall (0.8 - 0.2) / 0.8."""
    rule = dataclasses.replace(RULE, confirm_observed=0.8)
    unseen = H.detection(rule, time=2.0, observed_relevance=0.2, observations=6.0, view_bins=5, voxel_count=20,
                         mean_relevance=0.95)
    assert unseen["failed"] == ["observed"] and not unseen["confirmed"]
    record = H.record(config={"detect": dataclasses.asdict(rule)}, trace=H.trace([0, 9, 9]),
                      replans=[H.replan(1.0, 20, index=0)], detections=[unseen])
    miss = closest_miss(record)
    assert (miss.rule, miss.failed) == ("observed", ("observed",)) and miss.shortfall == pytest.approx(0.75)


def test_perception_rows_and_table_hand_worked(tmp_path):
    _perception_sweep(tmp_path)
    records = collect_episodes(tmp_path)  # both schemas validate
    rows = {r["method"]: r for r in perception_rows(records)}
    v, s = rows["vista"], rows["semantic"]
    assert (v["episodes"], v["traced"], v["seen"], v["in_map"], v["detected"], v["confirmed"]) == (5, 5, 4, 4, 3, 1)
    # pixels -> voxels: 1.0, 0.5, 2.0, 0.5 (median 0.75); voxels -> detection: 1.0, 3.0, 1.0; detection ->
    # confirmation: 0.0.
    assert v["latency"][("first_pixels", "first_voxels")] == (pytest.approx(0.75), 4)
    assert v["latency"][("first_voxels", "first_detection")] == (pytest.approx(1.0), 3)
    assert v["latency"][("first_detection", "confirmation")] == (pytest.approx(0.0), 1)
    assert v["unconfirmed"] == 3 and v["several"] == 1
    assert v["misses"] == {"never detected": 1, "relevance": 1, "voxels": 1, "view_sectors": 0, "observed": 0}
    assert (s["traced"], s["seen"], s["in_map"], s["detected"], s["confirmed"]) == (0, None, 1, 1, 0)
    assert s["latency"][("first_pixels", "first_voxels")] == (None, 0)
    assert s["misses"] == {"never detected": 0, "relevance": 0, "voxels": 0, "view_sectors": 1, "observed": 0}
    text = write_report(tmp_path)
    assert "| easy | vista | 5 | 4 | 4 | 3 | 1 | 0.8 (n=4) | 1.0 (n=3) | 0.0 (n=1) |" in text
    assert "| easy | semantic | 2 | n/a | 1 | 1 | 0 | n/a | 1.0 (n=1) | n/a |" in text
    assert "| easy | vista | 3 | 1 | 1 | 1 | 0 | 0 | 1 |" in text
    assert "| easy | semantic | 1 | 0 | 0 | 0 | 1 | 0 | 0 |" in text
    assert "| easy | semantic | 2 | 0.0 [0.0, 65.8] |" in text  # the old records' main row renders as before
    # A group mixing traced and untraced episodes says how many were traced.
    mixed_text = "\n".join(perception_text([dict(r, method="vista") for r in records if r["seed"] == 0]))
    assert "| easy | vista | 2 | 1 (of 1 traced) | 2 | 2 | 1 |" in mixed_text


def test_report_of_old_results_without_a_trace(tmp_path):
    """The committed CPU study (schema vista.explore/1): the report renders, the trace columns n/a."""
    root = REPO / "docs" / "explore_cpu"
    text = write_report(root, tmp_path)
    assert "## Perception trace" in text and (tmp_path / "report.md").is_file()
    rows = perception_rows(collect_episodes(root))
    assert sum(r["episodes"] for r in rows) == 100 and all(r["seen"] is None for r in rows)
    assert sum(r["in_map"] for r in rows) == 92  # docs/explore.md: the ladder entered the map in 92 of 100
    assert sum(r["confirmed"] for r in rows) == 13  # the 13 successes
