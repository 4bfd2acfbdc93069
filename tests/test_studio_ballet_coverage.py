"""The Ballet sequences cover what the test sequence holds (ground truth only, nothing rendered).

Table 2 trains on four sequences and tests on the fifth (``turns``). A rotation-invariant
descriptor can only be mapped to poses the training sequences hold, and the facing can only
be read off training frames seen from all sides: every sequence faces the whole circle, and
every test pose has a near training pose once the facing is set aside.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mvvbench.embeddings.floors import nearest_pose_indices
from mvvbench.embeddings.yaw import facing_free, yaw_of
from mvvbench.evaluation import joint_angle_error_deg
from mvvbench.studio.studio import Studio
from mvvbench.studio.synthesise import plan


@pytest.fixture(scope="module")
def quick_plans(compose_config):
    cfg = compose_config("synth", ["profile=quick", "dataset=ballet", "output=unused"])
    return {p.name: p for p in plan(cfg, Studio.from_config(cfg), Path("unused"))}


def test_every_ballet_sequence_faces_the_whole_circle_at_the_quick_profile(quick_plans):
    for name, sequence in quick_plans.items():
        yaw = np.degrees(np.unwrap(yaw_of(sequence.local_rotations[:, 0])))
        assert np.ptp(yaw) >= 300.0, f"{name}: the root yaw spans only {np.ptp(yaw):.0f} deg"
        step = np.abs(np.diff(yaw)).max()
        assert step < 45.0, f"{name}: the facing jumps {step:.0f} deg between frames (pirouettes reach ~30)"


def test_the_test_sequences_poses_have_near_neighbours_in_the_training_sequences(quick_plans):
    test = quick_plans["turns"]
    training = np.concatenate([p.local_rotations for name, p in quick_plans.items() if name != "turns"])
    nearest, _ = nearest_pose_indices(facing_free(test.local_rotations), facing_free(training))
    # Joints 1..20: the root's facing is the facing stage's business, its tilt is nil here.
    errors = joint_angle_error_deg(test.local_rotations, training[nearest])[:, 1:].mean(axis=1)
    assert errors.mean() < 5.0 and errors.max() < 8.0, (errors.mean(), errors.max())
