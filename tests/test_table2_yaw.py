"""Facing (yaw) of the root rotation, its estimate from spatial histograms, and the MEAN/ORACLE poses."""

from __future__ import annotations

import numpy as np
import pytest
from support.quaternion import angle_between, rotate

from mvvbench.embeddings.floors import mean_pose, nearest_pose_indices
from mvvbench.embeddings.yaw import (
    about_vertical,
    aligned_distances,
    estimate_yaw,
    facing_free,
    longitude_spectra,
    shift_to_yaw,
    with_root_yaw,
    with_yaw_of,
    wrap_angle,
    yaw_of,
)
from mvvbench.skeleton import quaternion as quat
from mvvbench.volume import shell_edges, spherical_histogram

N = 32


def _unit(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    q = rng.normal(size=(*shape, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _tilted(rng: np.random.Generator, count: int, max_tilt: float = 0.6) -> np.ndarray:
    """Rotations of random yaw and a tilt below ``max_tilt`` radians (a standing performer's hips)."""
    axis = rng.normal(size=(count, 3))
    axis[:, 2] = 0.0
    axis *= rng.uniform(0, max_tilt, (count, 1)) / np.linalg.norm(axis, axis=1, keepdims=True)
    return quat.multiply(about_vertical(rng.uniform(-np.pi, np.pi, count)), quat.from_axis_angle(axis))


def test_turning_about_the_vertical_adds_to_the_yaw_and_keeps_the_tilt():
    rng = np.random.default_rng(0)
    q = _tilted(rng, 50)
    turn = rng.uniform(-np.pi, np.pi, 50)
    turned = quat.multiply(about_vertical(turn), q)
    np.testing.assert_allclose(wrap_angle(yaw_of(turned) - yaw_of(q) - turn), 0.0, atol=1e-9)
    up = np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(rotate(turned, up)[:, 2], rotate(q, up)[:, 2], atol=1e-12)


def test_setting_the_yaw_replaces_it_and_leaves_a_pure_tilt_at_zero():
    rng = np.random.default_rng(1)
    q = _unit(rng, (40,))
    target = rng.uniform(-np.pi, np.pi, 40)
    np.testing.assert_allclose(wrap_angle(yaw_of(with_yaw_of(q, target)) - target), 0.0, atol=1e-9)
    level = with_yaw_of(q, 0.0)
    np.testing.assert_allclose(level[:, 3], 0.0, atol=1e-12)  # no twist about Z is left
    np.testing.assert_allclose(angle_between(quat.multiply(about_vertical(yaw_of(q)), level), q), 0, atol=1e-7)


def test_root_yaw_changes_only_joint_zero():
    rng = np.random.default_rng(2)
    rotations = _unit(rng, (6, 21))
    free = facing_free(rotations)
    np.testing.assert_allclose(yaw_of(free[:, 0]), 0.0, atol=1e-9)
    np.testing.assert_array_equal(free[:, 1:], rotations[:, 1:])
    back = with_root_yaw(free, yaw_of(rotations[:, 0]))
    np.testing.assert_allclose(angle_between(back, rotations), 0.0, atol=1e-7)


def test_a_rolled_copy_aligns_at_its_shift_with_zero_distance():
    rng = np.random.default_rng(3)
    reference = rng.random((4, 5, N, N))
    shifts = np.array([3, -7, 0, 12])
    query = np.stack([np.roll(reference[i], s, axis=-1) for i, s in enumerate(shifts)])
    distances, found = aligned_distances(longitude_spectra(query), longitude_spectra(reference), columns=N)
    np.testing.assert_allclose(np.diag(found), shifts, atol=1e-9)
    np.testing.assert_allclose(np.diag(distances), 0.0, atol=1e-4)  # sqrt of a cancelled difference
    brute = min(np.linalg.norm(query[0] - np.roll(reference[1], s, axis=-1)) for s in range(N))
    assert distances[0, 1] == pytest.approx(brute)
    summed = longitude_spectra(query, latitude_bands=4)
    assert summed.shape == (4, 5 * 4, N // 2 + 1)
    _, found_banded = aligned_distances(summed, longitude_spectra(reference, latitude_bands=4), columns=N)
    np.testing.assert_allclose(np.diag(found_banded), shifts, atol=1e-9)


def _performer_histogram(points: np.ndarray, occupancy: np.ndarray, yaw: float) -> np.ndarray:
    """Eq. 7 histogram of a voxel cloud turned by ``yaw`` about the vertical through its centroid."""
    centre = (points * occupancy[:, None]).sum(0) / occupancy.sum()
    c, s = np.cos(yaw), np.sin(yaw)
    turned = (points - centre) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T + centre
    return spherical_histogram(turned, occupancy, centre, bins=N, edges=shell_edges(1.0), steepness=20.0, threshold=0.3)


def _figure(rng: np.random.Generator, arm: float) -> tuple[np.ndarray, np.ndarray]:
    """A voxel figure with no rotational symmetry: a trunk, an arm at angle ``arm`` and a bent leg."""
    parts = [
        rng.normal([0, 0, 1.0], [0.12, 0.08, 0.3], (3000, 3)),
        np.array([0, 0, 1.3]) + np.outer(rng.uniform(0.1, 0.7, 800), [np.cos(arm), np.sin(arm), 0.2]),
        np.array([0.1, 0, 0.5]) + np.outer(rng.uniform(0, 0.5, 800), [0.3, -0.6, -0.7]),
    ]
    points = np.concatenate(parts) + rng.normal(0, 0.01, (4600, 3))
    return points, rng.uniform(0.6, 1.0, len(points)).astype(np.float32)


def test_a_rotated_copys_yaw_is_recovered_from_synthetic_histograms():
    rng = np.random.default_rng(4)
    figures = [_figure(rng, arm) for arm in (0.3, 2.0, -1.2)]
    reference_yaw = np.array([0.4, -2.5, 1.9])
    reference = np.stack([_performer_histogram(p, o, y) for (p, o), y in zip(figures, reference_yaw)])
    turns = rng.uniform(-np.pi, np.pi, 6)  # not whole columns: the refinement has to interpolate
    query = np.stack([_performer_histogram(*figures[i % 3], reference_yaw[i % 3] + t) for i, t in enumerate(turns)])
    yaw = estimate_yaw(longitude_spectra(query), longitude_spectra(reference), reference_yaw, columns=N)
    truth = wrap_angle(reference_yaw[np.arange(6) % 3] + turns)
    errors = np.degrees(np.abs(wrap_angle(yaw - truth)))
    assert errors.max() < 0.5 * 360 / N, errors


def test_yaw_proposals_come_from_the_candidates_only_and_are_averaged_on_the_circle():
    rng = np.random.default_rng(5)
    reference = rng.random((3, 5, N, N))
    query = np.roll(reference[:1], 4, axis=-1)
    reference_yaw = np.array([0.0, 1.0, -1.0])
    spectra = longitude_spectra(query), longitude_spectra(reference)
    expected = shift_to_yaw(4, N)
    assert estimate_yaw(*spectra, reference_yaw, columns=N)[0] == pytest.approx(expected)
    elsewhere = estimate_yaw(*spectra, reference_yaw, columns=N, candidates=np.array([[1, 2]]))
    assert abs(elsewhere[0] - expected) > 0.1
    near_pi = np.array([np.pi - 0.05, 0.0, 0.0])
    both = np.stack([reference[0], reference[0], reference[2]])
    mean = estimate_yaw(
        longitude_spectra(both[:1]), longitude_spectra(both), np.array([np.pi - 0.05, -np.pi + 0.05, 0]), columns=N, neighbours=2
    )
    assert abs(wrap_angle(mean[0] - np.pi)) < 1e-9, "the mean of yaws either side of pi is pi, not 0"
    with pytest.raises(ValueError, match="neighbours"):
        estimate_yaw(*spectra, near_pi, columns=N, neighbours=4)


def test_mean_pose_is_sign_blind_and_the_oracle_finds_the_closest_training_pose():
    rng = np.random.default_rng(6)
    pose = _unit(rng, (21,))
    signs = rng.choice([-1.0, 1.0], size=(9, 21, 1))
    np.testing.assert_allclose(angle_between(mean_pose(signs * pose[None]), pose), 0.0, atol=1e-7)
    training = _unit(rng, (30, 21))
    noise = quat.from_axis_angle(rng.normal(0, 0.02, (5, 21, 3)))
    picks = np.array([4, 17, 17, 0, 29])
    query = -quat.multiply(training[picks], noise)
    found, angle = nearest_pose_indices(query, training)
    np.testing.assert_array_equal(found, picks)
    expected = np.degrees(angle_between(query, training[picks])).mean(axis=1)
    np.testing.assert_allclose(angle, expected, atol=1e-6)
