"""The studio's renderer: analytic ray casts, occlusion, the blue screen, determinism."""

import numpy as np
import pytest

from mvvbench.capture.camera import Camera
from mvvbench.skeleton.joints import NUM_JOINTS
from mvvbench.skeleton.kinematics import mirror_local_rotations
from mvvbench.studio.backdrop import make_backdrop
from mvvbench.studio.poses import rom_pose_classes
from mvvbench.studio.raycast import Primitives, ViewRays, cast
from mvvbench.studio.studio import Studio, rng_for


@pytest.fixture(scope="module")
def synth_config(compose_config):
    """``synth_config(*overrides)``: the smoke ``synth`` config with ``overrides``."""
    return lambda *overrides: compose_config("synth", ["profile=smoke", "output=unused", *overrides])


def solids(capsules=(), ellipsoids=()) -> Primitives:
    caps = list(capsules)
    ells = list(ellipsoids)
    return Primitives(
        capsule_a=np.array([c[0] for c in caps]).reshape(-1, 3),
        capsule_b=np.array([c[1] for c in caps]).reshape(-1, 3),
        capsule_radius=np.array([c[2] for c in caps]),
        capsule_colour=np.array([c[3] for c in caps]).reshape(-1, 3),
        ellipsoid_centre=np.array([e[0] for e in ells]).reshape(-1, 3),
        ellipsoid_axes=np.array([np.eye(3) for _ in ells]).reshape(-1, 3, 3),
        ellipsoid_radii=np.array([e[1] for e in ells]).reshape(-1, 3),
        ellipsoid_colour=np.array([e[2] for e in ells]).reshape(-1, 3),
    )


@pytest.fixture(scope="module")
def front_camera() -> ViewRays:
    camera = Camera.look_at("front", np.array([0.0, -5.0, 1.0]), np.array([0.0, 0.0, 1.0]), focal_px=200.0, width=101, height=81)
    return ViewRays.of(camera)


def test_sphere_capsule_depth_and_silhouette_radius(front_camera):
    ball = solids(capsules=[(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]), 0.5, (1.0, 0.0, 0.0))])
    hits = cast(front_camera, ball)
    assert hits.depth[40, 50] == pytest.approx(4.5, abs=1e-9)
    # silhouette half-width along the centre row: the sphere's tangent cone, f * r / sqrt(d^2 - r^2)
    expected = 200.0 * 0.5 / np.sqrt(5.0**2 - 0.5**2)
    assert abs(hits.mask[40].sum() / 2 - expected) <= 1.0


def test_nearer_solid_occludes_the_farther_one(front_camera):
    near = (np.array([0.0, -1.0, 1.0]), np.array([0.2, 0.2, 0.2]), (0.0, 1.0, 0.0))
    far = (np.array([0.0, 1.0, 1.0]), np.array([0.6, 0.6, 0.6]), (0.0, 0.0, 1.0))
    for order in ([near, far], [far, near]):
        hits = cast(front_camera, solids(ellipsoids=order))
        centre = np.flatnonzero(hits.pixels == 40 * 101 + 50)[0]
        np.testing.assert_array_equal(hits.albedo[centre], near[2])


def test_capsule_side_normal_points_away_from_the_axis(front_camera):
    rod = solids(capsules=[(np.array([-1.0, 0.0, 1.0]), np.array([1.0, 0.0, 1.0]), 0.2, (1.0, 1.0, 1.0))])
    hits = cast(front_camera, rod)
    centre = np.flatnonzero(hits.pixels == 40 * 101 + 50)[0]
    np.testing.assert_allclose(hits.normal[centre], [0, -1, 0], atol=1e-9)


def test_distorted_camera_rays_still_hit_what_projects_there():
    camera = Camera.look_at(
        "wide",
        np.array([0.0, -4.0, 1.0]),
        np.array([0.0, 0.0, 1.0]),
        focal_px=80.0,
        width=120,
        height=90,
        dist=np.array([-0.2, 0.05, 0.0, 0.0, 0.0]),
    )
    rays = ViewRays.of(camera)
    centre = np.array([1.2, 0.0, 1.6])
    hits = cast(rays, solids(ellipsoids=[(centre, np.array([0.1, 0.1, 0.1]), (1.0, 1.0, 1.0))]))
    u, v = np.round(camera.project(centre[None])[0]).astype(int)
    assert hits.mask[v, u]


def test_empty_studio_is_blue_enough_for_a_chroma_matte(synth_config):
    cfg = synth_config("dataset=rom")
    camera = Camera.look_at("c", np.array([4.0, 0.0, 2.5]), np.array([0.0, 0.0, 1.0]), focal_px=100.0, width=80, height=60)
    plate = make_backdrop(ViewRays.of(camera), cfg.backdrop, centre=np.zeros(3), wall_radius_m=6.0, rng=rng_for(0, "lamps")).image
    blue_fraction = plate[..., 0] / np.maximum(plate.sum(-1), 1)
    assert np.median(blue_fraction) > 0.5


def test_rendering_is_deterministic_by_seed_and_noisy_across_seeds(synth_config):
    cfg = synth_config("dataset=rom", "studio.image_width=64", "studio.image_height=48")
    studio = Studio.from_config(cfg)
    q = rom_pose_classes(cfg.dataset)[0].rotations
    root = np.array([0.0, 0.0, 0.93])
    a = studio.encode(studio.render(0, q, root, rng_for(0, "noise", 0, 0))[0])
    b = studio.encode(studio.render(0, q, root, rng_for(0, "noise", 0, 0))[0])
    c = studio.encode(studio.render(0, q, root, rng_for(0, "noise", 0, 1))[0])
    assert a == b and a != c


def test_rom_classes_are_twenty_with_mirrored_pairs(synth_config):
    classes = rom_pose_classes(synth_config("dataset=rom").dataset)
    names = [c.name for c in classes]
    assert len(names) == 20 == len(set(names))
    lefts = [n for n in names if n.startswith("left_")]
    assert len(lefts) >= 6 and all(n.replace("left_", "right_", 1) in names for n in lefts)
    by_name = {c.name: c.rotations for c in classes}
    for left in lefts:
        np.testing.assert_allclose(by_name[left.replace("left_", "right_", 1)], mirror_local_rotations(by_name[left]))
    assert all(c.rotations.shape == (NUM_JOINTS, 4) for c in classes)
