"""Metric properties: the analytic cases that pin each definition down."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from sklearn.metrics import average_precision_score

from mvvbench.evaluation import (
    accuracy,
    confusion_matrix,
    cumulative_position_error_mm,
    joint_angle_error_deg,
    joint_position_error_mm,
    mean_average_precision,
    mpjpe_mm,
    pa_mpjpe_mm,
    pck,
    per_frame_angle_error_deg,
    pose_error_summary,
    root_yaw_error_deg,
    temporal_errors_mm,
    yaw_aligned,
    yaw_aligned_mpjpe_mm,
)


def _random_quaternions(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    q = rng.normal(size=(*shape, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _skeleton_positions(rng: np.random.Generator, frames: int) -> np.ndarray:
    return rng.normal(scale=0.4, size=(frames, 21, 3))


def test_angle_between_q_and_minus_q_is_zero():
    q = _random_quaternions(np.random.default_rng(0), (7, 21))
    np.testing.assert_allclose(joint_angle_error_deg(q, -q), 0.0, atol=1e-5)


def test_ninety_degree_rotation_gives_ninety():
    rng = np.random.default_rng(1)
    q_true = _random_quaternions(rng, (5, 21))
    axes = rng.normal(size=(5, 21, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    turn = Rotation.from_rotvec((np.pi / 2 * axes).reshape(-1, 3))
    q_est = (Rotation.from_quat(q_true.reshape(-1, 4), scalar_first=True) * turn).as_quat(scalar_first=True)
    np.testing.assert_allclose(joint_angle_error_deg(q_true, q_est.reshape(5, 21, 4)), 90.0, atol=1e-6)


def test_angle_error_is_at_most_180_and_matches_the_relative_rotation_magnitude():
    rng = np.random.default_rng(2)
    q_est, q_true = _random_quaternions(rng, (50, 21)), _random_quaternions(rng, (50, 21))
    angles = joint_angle_error_deg(q_true, q_est)
    relative = Rotation.from_quat(q_est.reshape(-1, 4), scalar_first=True).inv() * Rotation.from_quat(
        q_true.reshape(-1, 4), scalar_first=True
    )
    np.testing.assert_allclose(angles.ravel(), np.degrees(relative.magnitude()), atol=1e-6)
    assert angles.max() <= 180.0
    assert per_frame_angle_error_deg(q_true, q_est).shape == (50,)


def test_angle_error_names_a_zero_quaternion():
    q = _random_quaternions(np.random.default_rng(3), (2, 21))
    bad = q.copy()
    bad[1, 4] = 0.0
    with pytest.raises(ValueError, match=r"estimate holds a zero quaternion at index \(1, 4\)"):
        joint_angle_error_deg(q, bad)
    with pytest.raises(ValueError, match=r"ground truth holds a zero quaternion at index \(1, 4\)"):
        joint_angle_error_deg(bad, q)


def test_mpjpe_of_a_translated_skeleton_equals_the_translation():
    p = _skeleton_positions(np.random.default_rng(4), 6)
    shift = np.array([0.03, -0.04, 0.0])  # 50 mm
    assert mpjpe_mm(p, p + shift) == pytest.approx(50.0)
    assert cumulative_position_error_mm(p, p + shift) == pytest.approx(21 * 50.0)
    np.testing.assert_allclose(joint_position_error_mm(p, p + shift), 50.0)


def test_pa_mpjpe_ignores_a_similarity_transform_but_not_a_deformation():
    rng = np.random.default_rng(5)
    p = _skeleton_positions(rng, 4)
    rotation = Rotation.from_rotvec([0.3, -1.1, 0.7])
    moved = 1.3 * rotation.apply(p.reshape(-1, 3)).reshape(p.shape) + np.array([0.5, 2.0, -1.0])
    assert pa_mpjpe_mm(p, moved) == pytest.approx(0.0, abs=1e-6)
    deformed = p.copy()
    deformed[:, 8] += np.array([0.2, 0.0, 0.0])
    moved_deformed = 1.3 * rotation.apply(deformed.reshape(-1, 3)).reshape(p.shape) + np.array([0.5, 2.0, -1.0])
    assert pa_mpjpe_mm(p, deformed) > 1.0
    assert pa_mpjpe_mm(p, moved_deformed) == pytest.approx(pa_mpjpe_mm(p, deformed), rel=1e-9)


def test_pa_mpjpe_does_not_use_a_reflection():
    p = _skeleton_positions(np.random.default_rng(6), 3)
    mirrored = p * np.array([-1.0, 1.0, 1.0])
    assert pa_mpjpe_mm(p, mirrored) > 1.0


def test_pck_counts_joints_strictly_inside_the_threshold():
    p = np.zeros((2, 21, 3))
    est = p.copy()
    est[0, :10, 0] = 0.1  # 100 mm: inside
    est[1, :, 0] = 0.2  # 200 mm: outside
    assert pck(p, est, threshold_mm=150.0) == pytest.approx(21 / 42)


def _moving_truth(frames: int = 40) -> np.ndarray:
    """(T, 21, 3) metres: every joint on its own circle-ish path, the root included."""
    t = np.linspace(0, 1, frames)[:, None, None]
    return np.sin(2 * np.pi * t + np.arange(21)[None, :, None] * np.ones(3)) * 0.3


def test_temporal_errors_are_zero_for_the_truth_and_for_a_constant_offset_or_facing():
    truth = _moving_truth()
    assert temporal_errors_mm(truth, truth) == pytest.approx({"velocity_error_mm": 0.0, "acceleration_error_mm": 0.0}, abs=1e-9)
    # Root-relative: a constant translation moves nothing.
    assert temporal_errors_mm(truth, truth + 0.1)["velocity_error_mm"] == pytest.approx(0.0, abs=1e-9)
    # Yaw-aligned: the whole body turned about the vertical through its root keeps its motion.
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    root = truth[:, :1]
    turned = root + (truth - root) @ turn.T
    assert temporal_errors_mm(truth, turned)["velocity_error_mm"] == pytest.approx(0.0, abs=1e-9)


def test_temporal_errors_grow_with_noise_and_a_still_estimate_is_not_rewarded():
    rng = np.random.default_rng(7)
    truth = _moving_truth()
    noisy = truth + rng.normal(scale=0.02, size=truth.shape)
    assert temporal_errors_mm(truth, noisy)["velocity_error_mm"] > 10.0
    assert temporal_errors_mm(truth, noisy)["acceleration_error_mm"] > temporal_errors_mm(truth, noisy)["velocity_error_mm"]
    # A mean-speed difference would score a still pose as perfectly smooth (negative jitter); the
    # velocity error scores it at least on the order of the truth's own root-relative motion.
    still = np.repeat(truth[:1], len(truth), axis=0)
    relative = truth - truth[:, :1]
    truth_speed_mm = float(np.linalg.norm(np.diff(relative, axis=0), axis=-1).mean() * 1000.0)
    assert temporal_errors_mm(truth, still)["velocity_error_mm"] > 0.5 * truth_speed_mm


def test_temporal_errors_need_three_frames():
    with pytest.raises(ValueError, match="T >= 3"):
        temporal_errors_mm(np.zeros((2, 21, 3)), np.zeros((2, 21, 3)))


def test_pose_error_summary_has_the_tracking_contract_keys():
    rng = np.random.default_rng(8)
    p = _skeleton_positions(rng, 5)
    q = _random_quaternions(rng, (5, 21))
    summary = pose_error_summary(p, p + 0.01, q, q)
    assert set(summary) == {
        "position_error_mm",
        "position_error_cumulative_mm",
        "position_error_yaw_aligned_mm",
        "pa_mpjpe_mm",
        "pck150_pct",
        "velocity_error_mm",
        "acceleration_error_mm",
        "angle_error_deg",
        "angle_error_nonroot_deg",
        "root_yaw_error_deg",
    }
    assert summary["pck150_pct"] == pytest.approx(100.0)
    assert set(pose_error_summary(p, p)).isdisjoint({"angle_error_deg", "angle_error_nonroot_deg", "root_yaw_error_deg"})


def _turned_about_vertical(p: np.ndarray, centre: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    turn = Rotation.from_euler("z", np.asarray(yaw)[:, None])
    out = np.empty_like(p)
    for i in range(len(p)):
        out[i] = turn[i].apply(p[i] - centre[i]) + centre[i]
    return out


def test_yaw_aligned_error_forgives_a_turn_about_the_vertical_through_the_root():
    rng = np.random.default_rng(10)
    p_true = _skeleton_positions(rng, 6)
    p_est = _turned_about_vertical(p_true, p_true[:, 0], rng.uniform(-np.pi, np.pi, 6))
    assert mpjpe_mm(p_true, p_est) > 50.0
    assert yaw_aligned_mpjpe_mm(p_true, p_est) == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(yaw_aligned(truth_m=p_true, estimate_m=p_est), p_true, atol=1e-9)


def test_yaw_aligned_turns_the_estimate_about_its_own_root_not_the_truth():
    rng = np.random.default_rng(14)
    p_true, p_est = _skeleton_positions(rng, 3), _skeleton_positions(rng, 3)
    aligned = yaw_aligned(p_true, p_est)
    np.testing.assert_allclose(aligned[:, 0], p_est[:, 0])
    np.testing.assert_allclose(aligned[..., 2], p_est[..., 2])


def test_yaw_aligned_error_keeps_tilt_height_and_root_errors():
    rng = np.random.default_rng(11)
    p_true = _skeleton_positions(rng, 4)
    lifted = p_true + np.array([0.0, 0.0, 0.05])  # 50 mm too high: no turn about Z can fix it
    assert yaw_aligned_mpjpe_mm(p_true, lifted) == pytest.approx(50.0)
    tilt = Rotation.from_euler("x", 0.3)
    tilted = np.stack([tilt.apply(f - f[0]) + f[0] for f in p_true])
    assert yaw_aligned_mpjpe_mm(p_true, tilted) > 10.0
    turned = _turned_about_vertical(lifted, lifted[:, 0], np.full(4, 1.0))
    assert yaw_aligned_mpjpe_mm(p_true, turned) == pytest.approx(50.0)
    assert yaw_aligned_mpjpe_mm(p_true, p_true) == pytest.approx(0.0)


def test_yaw_aligned_error_never_exceeds_the_squared_error_it_minimises():
    rng = np.random.default_rng(12)
    p_est, p_true = _skeleton_positions(rng, 20), _skeleton_positions(rng, 20)
    aligned = yaw_aligned(p_true, p_est)
    before = ((p_est - p_true) ** 2).sum(axis=(1, 2))
    after = ((aligned - p_true) ** 2).sum(axis=(1, 2))
    assert np.all(after <= before + 1e-12)
    for angle in np.linspace(-np.pi, np.pi, 13):
        other = _turned_about_vertical(p_est, p_est[:, 0], np.full(20, angle))
        assert np.all(after <= ((other - p_true) ** 2).sum(axis=(1, 2)) + 1e-12)


def test_nonroot_angle_error_ignores_the_root_and_root_yaw_error_reads_the_facing():
    rng = np.random.default_rng(13)
    q = _random_quaternions(rng, (8, 21))
    yaw = rng.uniform(-np.pi, np.pi, 8)
    turned = q.copy()
    turned[:, 0] = (Rotation.from_euler("z", yaw[:, None]) * Rotation.from_quat(q[:, 0], scalar_first=True)).as_quat(scalar_first=True)
    p = _skeleton_positions(rng, 8)
    summary = pose_error_summary(p, p, q, turned)
    assert summary["angle_error_nonroot_deg"] == pytest.approx(0.0, abs=1e-5)
    assert summary["angle_error_deg"] == pytest.approx(np.degrees(np.abs(yaw)).mean() / 21, rel=1e-6)
    np.testing.assert_allclose(root_yaw_error_deg(q, turned), np.degrees(np.abs(yaw)), atol=1e-6)
    np.testing.assert_allclose(root_yaw_error_deg(q, -turned), np.degrees(np.abs(yaw)), atol=1e-6)


def test_position_error_names_mismatched_shapes():
    with pytest.raises(ValueError, match=r"\(3, 21, 3\).*\(4, 21, 3\)"):
        mpjpe_mm(np.zeros((4, 21, 3)), np.zeros((3, 21, 3)))
    with pytest.raises(ValueError, match=r"\(..., J, 3\).*\(3, 21, 4\)"):
        mpjpe_mm(np.zeros((3, 21, 4)), np.zeros((3, 21, 4)))


def test_map_matches_scikit_learn_macro_average_precision_with_ties():
    rng = np.random.default_rng(9)
    y = np.concatenate([np.arange(20), rng.integers(0, 20, size=280)])
    scores = np.round(rng.normal(size=(300, 20)) + 1.5 * np.eye(20)[y], 1)  # rounding makes ties
    expected = average_precision_score(np.eye(20)[y], scores, average="macro")
    assert mean_average_precision(y, scores) == pytest.approx(expected, abs=1e-12)


def test_map_is_one_for_perfect_scores_and_uses_column_c_for_class_c():
    y = np.repeat(np.arange(4), 5)
    perfect = np.eye(4)[y]
    assert mean_average_precision(y, perfect) == pytest.approx(1.0)
    assert mean_average_precision(y, perfect[:, ::-1]) < 0.5


def test_map_rejects_scores_with_too_few_columns():
    with pytest.raises(ValueError, match="class 3 but scores have only 3 columns"):
        mean_average_precision(np.array([0, 1, 2, 3]), np.zeros((4, 3)))


def test_accuracy_and_confusion_matrix_agree():
    y_true = np.array([0, 0, 1, 2, 2, 2])
    y_pred = np.array([0, 1, 1, 2, 0, 2])
    matrix = confusion_matrix(y_true, y_pred, num_classes=4)
    assert matrix.shape == (4, 4)
    assert matrix[0, 1] == 1 and matrix[2, 0] == 1  # rows true, columns predicted
    assert matrix.sum() == 6
    assert accuracy(y_true, y_pred) == pytest.approx(np.trace(matrix) / 6)
