"""ROM left/right twins (``dataset.twins``) and facing (``dataset.facing_spread_deg``), planned only (nothing rendered).

``natural`` twins are as performers make them: asymmetric bodies, each side held its own way, a
dominant side shared by most performers; ``exact`` twins are mirror images on symmetric bodies.
The facing of a frame is uniform within the spread about the front (yaw 0).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from support.quaternion import angle_between, inverse

from mvvbench.base.config_checks import ConfigValueError, check
from mvvbench.embeddings.yaw import yaw_of
from mvvbench.skeleton import quaternion as quat
from mvvbench.skeleton.joints import JOINT_NAMES, MIRROR_INDEX
from mvvbench.skeleton.kinematics import mirror_local_rotations
from mvvbench.studio.studio import Studio
from mvvbench.studio.synthesise import SequencePlan, plan

LEFTS = [j for j, name in enumerate(JOINT_NAMES) if name.startswith("left_")]


@pytest.fixture(scope="module")
def rom_plan(compose_config):
    """``rom_plan(*overrides) -> (studio, plan)``: the smoke ROM (3 performers) planned with ``overrides``."""

    def make(*overrides: str) -> tuple[Studio, SequencePlan]:
        cfg = compose_config("synth", ["profile=smoke", "output=unused", "dataset=rom", *overrides])
        studio = Studio.from_config(cfg)
        (sequence,) = plan(cfg, studio, Path("rom.mcap"))
        return studio, sequence

    return make


def twin_frames(sequence: SequencePlan) -> list[tuple[int, int]]:
    """(left_X frame, right_X frame) of every repetition, by label."""
    names = [label.pose_name for label in sequence.labels]
    pairs = []
    for i, name in enumerate(names):
        if name.startswith("left_"):
            j = next(k for k in range(i + 1, len(names)) if names[k] == name.replace("left_", "right_", 1))
            assert sequence.labels[i].sequence == sequence.labels[j].sequence
            pairs.append((i, j))
    return pairs


def mirror_gap_deg(sequence: SequencePlan) -> np.ndarray:
    """Per twin pair, the mean angle (joints 1..20) between left_X and the mirror image of right_X."""
    q = sequence.local_rotations
    gaps = [angle_between(q[i, 1:], mirror_local_rotations(q[j])[1:]).mean() for i, j in twin_frames(sequence)]
    return np.degrees(gaps)


def test_exact_twins_without_variation_are_mirror_images_on_symmetric_bodies(rom_plan):
    studio, sequence = rom_plan("dataset.twins=exact", "dataset.variation_deg=0", "dataset.facing_spread_deg=0")
    q = sequence.local_rotations
    for i, j in twin_frames(sequence):
        np.testing.assert_allclose(angle_between(q[i], mirror_local_rotations(q[j])), 0.0, atol=1e-6)
    for performer in studio.performers:
        lengths = performer.skeleton.bone_lengths
        np.testing.assert_allclose(lengths[LEFTS], lengths[[MIRROR_INDEX[j] for j in LEFTS]], rtol=1e-12)


def test_natural_twins_differ_from_mirror_images_by_more_than_the_repetitions_noise(rom_plan):
    # The same generators draw the same repetition noise in both modes: the gap is the twins' own.
    _, exact = rom_plan("dataset.twins=exact", "studio.rom.repetitions=3")
    _, natural = rom_plan("dataset.twins=natural", "studio.rom.repetitions=3")
    exact_gap, natural_gap = mirror_gap_deg(exact), mirror_gap_deg(natural)
    assert natural_gap.mean() > exact_gap.mean() + 1.5, (natural_gap.mean(), exact_gap.mean())
    _, still = rom_plan("dataset.twins=natural", "dataset.variation_deg=0")
    assert mirror_gap_deg(still).min() > 2.0, "without repetition noise, natural twins are still no mirror images"


def test_natural_bodies_differ_left_to_right_by_a_few_percent(rom_plan):
    studio, _ = rom_plan("dataset.twins=natural", "studio.rom.performers=6")
    ratios = np.array(
        [p.skeleton.bone_lengths[LEFTS] / p.skeleton.bone_lengths[[MIRROR_INDEX[j] for j in LEFTS]] for p in studio.performers]
    )
    difference = np.abs(np.log(ratios))
    assert difference.min() > 0 and 0.005 < difference.mean() < 0.05 and difference.max() < 0.1, difference


def test_the_dominant_side_style_is_shared_by_right_handed_performers_and_habits_are_their_own(rom_plan):
    def twin_rotation(sequence: SequencePlan) -> np.ndarray:
        """Per performer (one repetition), what turns mirror(left_X) into right_X, joints 1..20."""
        q = sequence.local_rotations
        return np.stack([quat.multiply(inverse(mirror_local_rotations(q[i])[1:]), q[j, 1:]) for i, j in twin_frames(sequence)])

    still = ["dataset.variation_deg=0", "dataset.right_handed=1", "studio.rom.performers=3"]
    per_performer = twin_rotation(rom_plan(*still, "dataset.twin_asymmetry_deg=0")[1]).reshape(3, 8, 20, 4)
    np.testing.assert_allclose(angle_between(per_performer[1:], per_performer[:1]), 0.0, atol=1e-6)
    assert np.degrees(angle_between(per_performer[0], quat.IDENTITY)).mean() > 2.0
    habits = twin_rotation(rom_plan(*still, "dataset.dominance_deg=0")[1]).reshape(3, 8, 20, 4)
    assert np.degrees(angle_between(habits[1:], habits[:1])).mean() > 2.0


def frame_yaw_deg(sequence: SequencePlan) -> np.ndarray:
    return np.degrees(yaw_of(sequence.local_rotations[:, 0]))


def test_facing_spread_zero_faces_every_frame_to_the_front(rom_plan):
    _, sequence = rom_plan("dataset.facing_spread_deg=0", "dataset.variation_deg=0")
    np.testing.assert_allclose(frame_yaw_deg(sequence), 0.0, atol=1e-9)


def test_facing_spread_thirty_stays_within_thirty_degrees_and_uses_them(rom_plan):
    _, sequence = rom_plan("dataset.facing_spread_deg=30", "dataset.variation_deg=0", "studio.rom.repetitions=4")
    yaw = frame_yaw_deg(sequence)
    assert np.abs(yaw).max() <= 30.0 and np.abs(yaw).max() > 25.0 and abs(yaw.mean()) < 5.0, (yaw.min(), yaw.max(), yaw.mean())


def test_facing_spread_180_covers_the_circle(rom_plan):
    _, sequence = rom_plan("dataset.facing_spread_deg=180", "dataset.variation_deg=0", "studio.rom.repetitions=4")
    counts, _ = np.histogram(frame_yaw_deg(sequence), bins=8, range=(-180, 180))
    assert counts.min() >= 0.4 * len(sequence.labels) / 8, counts


def test_rom_plan_is_deterministic_for_a_seed(rom_plan):
    (_, a), (_, b), (_, c) = rom_plan("seed=3"), rom_plan("seed=3"), rom_plan("seed=4")
    np.testing.assert_array_equal(a.local_rotations, b.local_rotations)
    np.testing.assert_array_equal(a.root_positions, b.root_positions)
    assert not np.allclose(a.local_rotations, c.local_rotations)


@pytest.mark.parametrize(
    ("override", "message"), [("dataset.facing_spread_deg=200", r"in \[0, 180\]"), ("dataset.twins=mirror", "natural")]
)
def test_config_checks_refuse_a_spread_beyond_180_and_unknown_twins(compose_config, override, message):
    with pytest.raises(ConfigValueError, match=message):
        check(compose_config("synth", ["profile=smoke", "output=unused", "dataset=rom", override]))
