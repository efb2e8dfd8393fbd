"""detect_targets finds every relevant instance; confirmed needs relevance, size and view diversity."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import all_devices
from vista.cameras import Cameras
from vista.geometry import look_at
from vista.map.voxel_map import VoxelMap
from vista.plan import CONFIRM_RULES, DetectConfig, Detection, confirmed, detect_targets, failed_rules, rule_shortfalls
from vista.plan.detect import covered_sectors, view_sector_of_bins

K_NARROW = np.array([[100.0, 0.0, 4.0], [0.0, 100.0, 4.0], [0.0, 0.0, 1.0]])  # 8 x 8, 4.6 degrees wide


def _box(rng, lo, hi, n=400):
    return rng.uniform(lo, hi, (n, 3))


def _scene(device):
    rng = np.random.default_rng(0)
    vmap = VoxelMap([0.0, 0.0, 0.0], [4.0, 2.0, 1.2], 0.1, device=device)
    a = _box(rng, [0.82, 0.82, 0.32], [1.18, 1.18, 0.68])
    b = _box(rng, [2.82, 0.82, 0.32], [3.18, 1.18, 0.68])
    c = _box(rng, [2.02, 1.62, 0.32], [2.18, 1.78, 0.48])  # a third object, not relevant enough
    vmap.integrate_points(np.concatenate([a, b, c]))
    # A is seen from 8 directions around it, B from one.
    angles = np.arange(8) * np.pi / 4 + 0.1
    eyes = np.stack([1.0 + 0.6 * np.cos(angles), 1.0 + 0.6 * np.sin(angles), np.full(8, 0.5)], 1)
    vmap.integrate_cameras(Cameras(K_NARROW, look_at(eyes, np.tile([1.0, 1.0, 0.5], (8, 1))).numpy(), 8, 8))
    vmap.integrate_cameras(Cameras(K_NARROW, look_at(np.array([[3.0, 0.25, 0.5]]), np.array([[3.0, 1.0, 0.5]])).numpy(), 8, 8))
    occupied = vmap.occupied_indices().cpu().numpy()
    centres = vmap.voxel_centers().cpu().numpy()
    relevance = np.zeros(len(occupied), dtype=np.float32)
    in_a = np.all((centres > [0.8, 0.8, 0.3]) & (centres < [1.2, 1.2, 0.7]), axis=1)
    in_b = np.all((centres > [2.8, 0.8, 0.3]) & (centres < [3.2, 1.2, 0.7]), axis=1)
    in_c = np.all((centres > [2.0, 1.6, 0.3]) & (centres < [2.2, 1.8, 0.5]), axis=1)
    relevance[in_a] = np.linspace(0.8, 1.0, in_a.sum())
    relevance[in_b] = 0.9
    relevance[in_c] = 0.3
    vmap.set_relevance(relevance)
    return vmap, centres, in_a, in_b, relevance


@all_devices
def test_two_instances_detected_one_confirmed(device):
    vmap, centres, in_a, in_b, relevance = _scene(device)
    detections = detect_targets(vmap, threshold=0.5, view_sectors=12)
    assert len(detections) == 2  # the third object is below the threshold
    by_x = sorted(detections, key=lambda d: d.centroid[0])
    for detection, members in zip(by_x, (in_a, in_b)):
        np.testing.assert_allclose(detection.centroid, centres[members].mean(0), atol=1e-5)
        assert detection.voxel_count == members.sum()
        assert detection.mean_relevance == pytest.approx(relevance[members].mean(), rel=1e-5)
        assert detection.max_relevance == pytest.approx(relevance[members].max(), rel=1e-6)
        np.testing.assert_allclose(detection.lower, centres[members].min(0) - 0.05, atol=1e-6)
        np.testing.assert_allclose(detection.upper, centres[members].max(0) + 0.05, atol=1e-6)
        np.testing.assert_allclose(detection.extent, detection.upper - detection.lower)
    a, b = by_x
    assert a.view_bins >= 6  # eight cameras 45 degrees apart
    assert 1 <= b.view_bins <= 2  # one camera
    config = DetectConfig(threshold=0.5, confirm_relevance=0.6, min_voxels=4, min_view_bins=3)
    assert confirmed(a, config)
    assert not confirmed(b, config)  # detected, but seen from one side only
    assert confirmed(b, DetectConfig(min_view_bins=1))
    assert not confirmed(a, DetectConfig(min_voxels=a.voxel_count + 1))
    assert not confirmed(a, DetectConfig(confirm_relevance=0.95))
    # Best first: by mean relevance.
    assert [d.mean_relevance for d in detections] == sorted([d.mean_relevance for d in detections], reverse=True)
    assert detect_targets(vmap, threshold=0.95)[0].voxel_count < a.voxel_count
    assert detect_targets(vmap, threshold=1.5) == []
    assert detections[0].to_dict()["voxel_count"] == detections[0].voxel_count


def test_connectivity_apart_and_touching():
    vmap = VoxelMap([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 0.1, device="cpu")
    centres = np.array([[0.15, 0.15, 0.15], [0.35, 0.15, 0.15],  # one empty voxel between: two instances
                        [0.75, 0.75, 0.75], [0.85, 0.85, 0.85]])  # corner to corner: one instance
    vmap.integrate_points(centres)
    vmap.set_relevance(np.ones(4, dtype=np.float32))
    detections = detect_targets(vmap, threshold=0.5)
    assert sorted(d.voxel_count for d in detections) == [1, 1, 2]
    assert all(d.view_bins == 0 for d in detections)  # no camera has seen them


def test_view_sectors_of_bins():
    sector = view_sector_of_bins(486, 4)
    from vista.map.directions import bin_centers

    towards = -bin_centers(9)
    valid = np.linalg.norm(towards[:, :2], axis=1) > 1e-3
    assert (sector[~valid] == -1).all()
    azimuth = np.degrees(np.arctan2(towards[valid, 1], towards[valid, 0]))
    expected = np.floor((azimuth + 180.0) / 90.0).astype(int) % 4
    np.testing.assert_array_equal(sector[valid], expected)
    with pytest.raises(ValueError, match="view_sectors"):
        detect_targets(VoxelMap([0, 0, 0], [1, 1, 1], 0.5, device="cpu"), view_sectors=0)


def _detection(mean: float = 0.9, voxels: int = 10, bins: int = 5) -> Detection:
    """A hand-built detection with the values the stopping rule reads."""
    return Detection(centroid=np.zeros(3), lower=np.zeros(3), upper=np.ones(3), voxel_count=voxels,
                     mean_relevance=mean, max_relevance=max(mean, 0.95), view_bins=bins,
                     voxels=np.zeros((voxels, 3), dtype=np.int64))


def test_failed_rules_name_each_failing_rule_and_agree_with_confirmed():
    rule = DetectConfig(threshold=0.5, confirm_relevance=0.8, min_voxels=4, min_view_bins=3)
    cases = [((), _detection()),
             ((), _detection(mean=0.8, voxels=4, bins=3)),  # exactly at every requirement: passes
             (("relevance",), _detection(mean=0.79)),
             (("voxels",), _detection(voxels=3)),
             (("view_sectors",), _detection(bins=2)),
             (("relevance", "view_sectors"), _detection(mean=0.6, bins=0)),
             (("voxels", "view_sectors"), _detection(voxels=1, bins=1)),
             (("relevance", "voxels", "view_sectors"), _detection(mean=0.55, voxels=1, bins=1))]
    for expected, detection in cases:
        assert failed_rules(detection, rule) == expected
        assert failed_rules(detection.to_dict(), rule) == expected  # a results.json record reads the same
        assert confirmed(detection, rule) is (expected == ())
        short = rule_shortfalls(detection, rule)
        assert list(short) == [name for name in CONFIRM_RULES if name != "observed"]  # confirm_observed None
        assert {name for name, value in short.items() if value > 0} == set(expected)
    assert failed_rules(_detection(mean=float("nan")), rule) == ("relevance",)  # NaN never confirms
    # The library defaults: confirm_relevance 0.6, min_voxels 4, min_view_bins 3.
    assert failed_rules(_detection(mean=0.61, voxels=4, bins=2)) == ("view_sectors",)


def test_observed_rule_needs_what_the_camera_saw():
    rule = DetectConfig(threshold=0.5, confirm_relevance=0.8, min_voxels=4, min_view_bins=2, confirm_observed=0.8)
    seen = _detection()
    for observed, expected in ((0.9, ()), (0.8, ()), (0.79, ("observed",)), (None, ("observed",))):
        detection = Detection(**{**seen.__dict__, "observed_relevance": observed,
                                 "observations": 0.0 if observed is None else 12.0})
        assert failed_rules(detection, rule) == expected
        assert failed_rules(detection.to_dict(), rule) == expected
        assert confirmed(detection, rule) is (expected == ())
    assert list(rule_shortfalls(seen, rule)) == list(CONFIRM_RULES)
    # (0.8 - 0.4) / (0.8 - 0): half-way from no observed relevance to the requirement.
    half = Detection(**{**seen.__dict__, "observed_relevance": 0.4, "observations": 3.0})
    assert rule_shortfalls(half, rule)["observed"] == pytest.approx(0.5)
    assert rule_shortfalls(seen, rule)["observed"] == 1.0  # nothing observed: as far as can be
    # A record of a study made before the rule (no observed_relevance key) is judged on the others.
    legacy = {key: value for key, value in seen.to_dict().items() if key not in ("observed_relevance", "observations")}
    assert failed_rules(legacy, rule) == ()
    assert list(rule_shortfalls(legacy, rule)) == ["relevance", "voxels", "view_sectors"]
    with pytest.raises(ValueError, match="confirm_observed"):
        DetectConfig(confirm_observed=float("nan"))


@all_devices
def test_observed_relevance_of_a_cluster_is_its_voxels_pooled(device):
    vmap, centres, in_a, in_b, relevance = _scene(device)
    rng = np.random.default_rng(1)
    n = len(centres)
    counts = rng.integers(0, 5, n).astype(np.float64)
    counts[in_b] = 0  # B was never observed
    sums = counts * rng.uniform(0.0, 1.0, n)
    detections = detect_targets(vmap, threshold=0.5, observed=(sums, counts))
    a, b = sorted(detections, key=lambda d: d.centroid[0])
    assert a.observations == counts[in_a].sum()
    assert a.observed_relevance == pytest.approx(sums[in_a].sum() / counts[in_a].sum(), rel=1e-12)
    assert b.observed_relevance is None and b.observations == 0
    assert detect_targets(vmap, threshold=0.5)[0].observed_relevance is None  # no observations given
    with pytest.raises(ValueError, match="observed sums"):
        detect_targets(vmap, threshold=0.5, observed=(sums[:-1], counts))
    with pytest.raises(ValueError, match="observed"):
        detect_targets(vmap, threshold=0.5, observed=sums)


def test_rule_shortfalls_hand_worked():
    rule = DetectConfig(threshold=0.6, confirm_relevance=0.8, min_voxels=5, min_view_bins=4)
    # relevance (0.8 - 0.7) / (0.8 - 0.6) = 0.5; voxels (5 - 2) / (5 - 1) = 0.75; sectors (4 - 3) / 4 = 0.25.
    assert rule_shortfalls(_detection(mean=0.7, voxels=2, bins=3), rule) == pytest.approx(
        {"relevance": 0.5, "voxels": 0.75, "view_sectors": 0.25})
    # At the least a detection can be (relevance at the threshold, one voxel, no sector): 1 each.
    assert rule_shortfalls(_detection(mean=0.6, voxels=1, bins=0), rule) == pytest.approx(
        {"relevance": 1.0, "voxels": 1.0, "view_sectors": 1.0})
    # Below it (hand-made values no detection has): clipped to 1.
    assert rule_shortfalls(_detection(mean=0.2, voxels=0, bins=0), rule)["relevance"] == 1.0
    assert rule_shortfalls(_detection(), rule) == {"relevance": 0.0, "voxels": 0.0, "view_sectors": 0.0}
    # A rule that cannot fail a real detection (one voxel required) fails only a hand-made zero.
    one = DetectConfig(threshold=0.6, confirm_relevance=0.8, min_voxels=1, min_view_bins=4)
    assert rule_shortfalls(_detection(voxels=0), one)["voxels"] == 1.0
    assert rule_shortfalls(_detection(voxels=1), one)["voxels"] == 0.0


def test_covered_sectors_of_single_bins():
    sector = view_sector_of_bins(486, 12)
    covered = covered_sectors(np.eye(len(sector), dtype=bool), 486, 12)  # one bin set per row
    assert covered.shape == (len(sector), 12)
    horizontal = sector >= 0
    assert np.all(covered[horizontal].sum(1) == 1) and not covered[~horizontal].any()
    assert np.all(covered[np.flatnonzero(horizontal), sector[horizontal]])
    assert covered_sectors(np.ones(len(sector), dtype=bool), 486, 12).all()  # every bin: every sector
    with pytest.raises(ValueError, match="bins"):
        covered_sectors(np.ones(5, dtype=bool), 486, 12)
