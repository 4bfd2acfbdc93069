"""The Ballet sequences cover what the test sequence holds (ground truth only, nothing rendered).

Table 2 trains on four sequences and tests on the fifth (``turns``; the folds leave each out in
turn). The sequences are phrases of one vocabulary of moves: every move is in at least two of
them, so no held-out sequence takes a move out of training, and the held-out one shows known
moves in another order, tempo and facing. A rotation-invariant descriptor can only be mapped to
poses the training sequences hold, and the facing can only be read off training frames seen
from all sides: every sequence faces the whole circle, and every test pose has a near training
pose once the facing is set aside.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from mvvbench.embeddings.floors import nearest_pose_indices
from mvvbench.embeddings.yaw import facing_free, yaw_of
from mvvbench.evaluation import joint_angle_error_deg
from mvvbench.studio.poses import ballet_phrase
from mvvbench.studio.studio import Studio
from mvvbench.studio.synthesise import plan


@pytest.fixture(scope="module")
def quick_config(compose_config):
    return compose_config("synth", ["profile=quick", "dataset=ballet", "output=unused"])


@pytest.fixture(scope="module")
def quick_plans(quick_config):
    return {p.name: p for p in plan(quick_config, Studio.from_config(quick_config), Path("unused"))}


def test_every_move_occurs_in_at_least_two_sequences(quick_config):
    dataset = quick_config.dataset
    for move in dataset.moves:
        holding = [str(s.name) for s in dataset.sequences if any(e.move == move for e in s.moves)]
        assert len(holding) >= 2, f"move {move} is only in {holding}: leaving that sequence out removes it from training"


def test_every_move_is_danced_whole_within_the_quick_frames_of_two_sequences(quick_config):
    dataset = quick_config.dataset
    seconds = int(quick_config.studio.ballet.frames_per_sequence) / float(dataset.frame_rate)
    whole: dict[str, set[str]] = {str(move): set() for move in dataset.moves}
    for sequence in dataset.sequences:
        ends = np.cumsum([e.duration_s for e in ballet_phrase(sequence, dataset.moves)])
        for entry, end in zip(ballet_phrase(sequence, dataset.moves), ends, strict=True):
            if end <= seconds:
                whole[entry.move].add(str(sequence.name))
    assert all(len(names) >= 2 for names in whole.values()), whole


def test_each_sequence_at_the_quick_profile_holds_two_cycles_of_its_slowest_move(quick_config):
    dataset = quick_config.dataset
    seconds = int(quick_config.studio.ballet.frames_per_sequence) / float(dataset.frame_rate)
    for sequence in dataset.sequences:
        slowest = max(e.duration_s for e in ballet_phrase(sequence, dataset.moves))
        assert seconds >= 2 * slowest, f"{sequence.name}: {seconds} s hold less than two {slowest:.2f} s moves"


def test_the_ballet_sequences_keep_the_names_of_the_folds(quick_config):
    # Table 2's paper split tests on `turns` (the last name, sorted); the folds go by these names.
    assert [str(s.name) for s in quick_config.dataset.sequences] == ["plie", "arabesque", "releve", "port_de_bras", "turns"]


def test_a_sequence_naming_an_unknown_move_is_refused_with_the_vocabulary(quick_config):
    sequence = OmegaConf.create({"name": "odd", "moves": [{"move": "fouette"}]})
    with pytest.raises(ValueError, match=r"odd, move 0: unknown move 'fouette', expected one of \[.*'pirouette'"):
        ballet_phrase(sequence, quick_config.dataset.moves)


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
