"""Quaternion helpers: wxyz order everywhere, one round trip per conversion, sign-aware averaging.

The checks read the package's helpers through the tests' own (``tests/support/quaternion.py``:
angles between rotations, rotation vectors, Euler angles, rotating vectors).
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from support.quaternion import angle_between, rotate, to_axis_angle, to_euler

from mvvbench.skeleton import quaternion as quat


@pytest.fixture
def random_quaternions() -> np.ndarray:
    return Rotation.random(50, random_state=1).as_quat(scalar_first=True)


def same_rotation(a: np.ndarray, b: np.ndarray, atol: float = 1e-9) -> bool:
    return bool(np.all(angle_between(a, b) < atol * 1e3 + 1e-7))


def test_quarter_turn_about_z_is_scalar_first():
    q = quat.from_axis_angle(np.array([0.0, 0.0, np.pi / 2]))
    np.testing.assert_allclose(q, [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], atol=1e-12)
    np.testing.assert_allclose(quat.to_matrix(q) @ np.array([1.0, 0, 0]), [0, 1, 0], atol=1e-12)


def test_axis_angle_round_trip(random_quaternions):
    assert same_rotation(quat.from_axis_angle(to_axis_angle(random_quaternions)), random_quaternions)


def test_to_matrix_reads_wxyz(random_quaternions):
    xyzw = np.concatenate([random_quaternions[:, 1:], random_quaternions[:, :1]], axis=1)
    np.testing.assert_allclose(Rotation.from_quat(xyzw).as_matrix(), quat.to_matrix(random_quaternions), atol=1e-12)


def test_euler_round_trip(random_quaternions):
    for sequence in ("xyz", "ZXY"):
        angles = to_euler(random_quaternions, sequence, degrees=True)
        assert same_rotation(quat.from_euler(sequence, angles, degrees=True), random_quaternions)


def test_multiply_composes_like_matrices(random_quaternions):
    a, b = random_quaternions[:25], random_quaternions[25:]
    np.testing.assert_allclose(quat.to_matrix(quat.multiply(a, b)), quat.to_matrix(a) @ quat.to_matrix(b), atol=1e-12)


def test_slerp_ends_and_halves_the_angle(random_quaternions):
    a, b = random_quaternions[:25], random_quaternions[25:]
    assert same_rotation(quat.slerp(a, b, 0.0), a) and same_rotation(quat.slerp(a, b, 1.0), b)
    mid = quat.slerp(a, b, 0.5)
    np.testing.assert_allclose(angle_between(a, mid), angle_between(a, b) / 2, atol=1e-9)


def test_slerp_takes_the_short_arc_when_signs_disagree():
    a = quat.from_axis_angle(np.array([0.0, 0.0, 0.1]))
    b = -quat.from_axis_angle(np.array([0.0, 0.0, 0.3]))
    np.testing.assert_allclose(to_axis_angle(quat.slerp(a, b, 0.5)), [0, 0, 0.2], atol=1e-12)


def test_weighted_average_ignores_sign_flips():
    q = quat.from_axis_angle(np.array([[0.0, 0.0, 0.2], [0.0, 0.0, 0.4]]))
    flipped = q * np.array([[1.0], [-1.0]])
    mean = quat.weighted_average(flipped, np.array([1.0, 1.0]))
    np.testing.assert_allclose(to_axis_angle(mean), [0, 0, 0.3], atol=1e-3)


def test_weighted_average_follows_the_weights():
    q = quat.from_axis_angle(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.5]]))
    assert same_rotation(quat.weighted_average(q, np.array([0.0, 1.0])), q[1])


def test_weighted_average_rejects_all_zero_weights():
    with pytest.raises(ValueError, match="not all zero"):
        quat.weighted_average(np.tile(quat.IDENTITY, (2, 1)), np.zeros(2))


def test_align_signs_puts_q_on_the_reference_hemisphere(random_quaternions):
    aligned = quat.align_signs(-random_quaternions, random_quaternions)
    np.testing.assert_allclose(aligned, random_quaternions)


@pytest.mark.parametrize("v", [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.3, 0.3, -0.9]])
def test_minimal_rotation_takes_u_onto_v(v):
    u = np.array([1.0, 0.0, 0.0])
    q = quat.minimal_rotation(u, np.array(v))
    np.testing.assert_allclose(rotate(q, u), np.array(v) / np.linalg.norm(v), atol=1e-9)


def test_bad_shape_names_the_shape():
    with pytest.raises(ValueError, match=r"\(\.\.\., 4\) wxyz, got \(3,\)"):
        quat.to_matrix(np.zeros(3))
