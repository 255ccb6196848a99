"""Terrain tests: geometry read back from the built DART skeleton, seeding, spec validation, friction."""

from __future__ import annotations

import math

import numpy as np
import pytest
from dart_blocks import push_block

from quadturn.plant import Plant, Terrain, TerrainSpec


def dart_boxes(terrain: Terrain) -> list[tuple[str, np.ndarray, np.ndarray, float, float]]:
    """(name, center, size, yaw, friction) of every collision box of the DART terrain skeleton."""
    out = []
    for sn in terrain.skeleton.getBodyNode(0).getShapeNodes():
        assert sn.hasCollisionAspect() and sn.getShape().getType() == "BoxShape"
        T = sn.getWorldTransform()
        R = T.rotation()
        out.append((sn.getName(), T.translation().copy(), sn.getShape().getSize().copy(),
                    math.atan2(R[1, 0], R[0, 0]), sn.getDynamicsAspect().getFrictionCoeff()))
    return out


@pytest.mark.parametrize("direction", [1, -1])
def test_paper_terrain_four_bumps_at_stated_heights(direction):
    p = Plant(terrain=TerrainSpec.paper(radius=1.5, direction=direction))
    boxes = dart_boxes(p.terrain)
    ground = [b for b in boxes if b[0] == "ground"][0]
    assert ground[1][2] + ground[2][2] / 2 == pytest.approx(0.0, abs=1e-12)
    bumps = [b for b in boxes if b[0] != "ground"]
    assert len(bumps) == 4
    cx, cy = 0.0, 1.5 * direction
    polar = []
    for _, c, size, _, _ in bumps:
        assert c[2] - size[2] / 2 == pytest.approx(0.0, abs=1e-12)  # standing on the ground
        assert math.hypot(c[0] - cx, c[1] - cy) == pytest.approx(1.5)  # centred on the path circle
        polar.append(math.atan2(c[1] - cy, c[0] - cx))
    tops = [c[2] + s[2] / 2 for _, c, s, _, _ in bumps]
    # clockwise order around the circle (decreasing polar angle), starting at the first bump
    order = sorted(range(4), key=lambda i: (polar[0] - polar[i]) % (2 * math.pi))
    np.testing.assert_allclose([tops[i] for i in order], [0.017, 0.02, 0.015, 0.017], atol=1e-12)
    # the first bump is 45 degrees of travel after the start (start at polar angle -direction*pi/2)
    travel = direction * (polar[0] - (-direction * math.pi / 2))
    assert travel == pytest.approx(math.pi / 4)
    # the robot's start is on flat ground; the query agrees with the built geometry
    assert p.terrain.height_at(0.0, 0.0) == 0.0
    for (_, c, _, _, _), top in zip(bumps, tops, strict=True):
        assert p.terrain.height_at(c[0], c[1]) == pytest.approx(top)
    assert len(p.terrain.boxes()) == 4


def test_paper_placement_scales_with_radius():
    t = Terrain(TerrainSpec.paper(radius=3.0, direction=1))
    for c, _, _ in t.boxes():
        assert math.hypot(c[0], c[1] - 3.0) == pytest.approx(3.0)


def test_random_terrain_seeded():
    a = dart_boxes(Terrain(TerrainSpec.random(seed=7, max_height=0.03, density=2.0, extent=2.0)))
    b = dart_boxes(Terrain(TerrainSpec.random(seed=7, max_height=0.03, density=2.0, extent=2.0)))
    c = dart_boxes(Terrain(TerrainSpec.random(seed=8, max_height=0.03, density=2.0, extent=2.0)))
    assert len(a) == len(b) == 1 + 32  # ground + density * (2 extent)^2
    for x, y in zip(a, b, strict=True):
        assert x[0] == y[0] and np.array_equal(x[1], y[1]) and np.array_equal(x[2], y[2]) and x[3] == y[3]
    assert any(not np.array_equal(x[1], y[1]) for x, y in zip(a, c, strict=True))
    tops = [ctr[2] + s[2] / 2 for n, ctr, s, _, _ in a if n != "ground"]
    assert max(tops) <= 0.03 and min(tops) > 0


def test_random_terrain_keeps_start_clear_and_plant_stands_on_it():
    spec = TerrainSpec.random(seed=3, max_height=0.02, density=3.0, extent=2.0, clear_radius=0.6)
    p = Plant(terrain=spec)
    for ang in np.linspace(0, 2 * math.pi, 24, endpoint=False):
        for rad in (0.0, 0.3, 0.59):
            assert p.terrain.height_at(rad * math.cos(ang), rad * math.sin(ang)) == 0.0
    # with no clear zone, a box lies under a foot and the default base height lifts the robot onto it
    crowded = TerrainSpec.random(seed=1, max_height=0.02, density=30.0, extent=1.0, clear_radius=0.0)
    q = Plant(terrain=crowded)
    feet = q.read("foot_pos").reshape(4, 3)
    under = [q.terrain.height_at(x, y) for x, y, _ in feet]
    assert max(under) > 0
    np.testing.assert_array_less(np.array(under) + q.robot.foot_radius - 1e-12, feet[:, 2])
    assert min(feet[:, 2] - np.array(under)) == pytest.approx(q.robot.foot_radius)


def test_friction_coefficients_in_dart():
    """By default (the paper's pair) the terrain's shapes hold the static 0.9 and each foot the coefficient of its
    slip state (DART's contact uses the smaller: the foot's); with one coefficient (friction_static null) the
    terrain holds 0.6 and the feet more (the contact uses the terrain's)."""
    p = Plant(terrain=TerrainSpec.paper())
    assert {b[4] for b in dart_boxes(p.terrain)} == {0.9}
    one = Plant(terrain=TerrainSpec.paper(friction_static=None))
    assert {b[4] for b in dart_boxes(one.terrain)} == {0.6}
    for leg in ("LF", "RH"):
        sn = [s for s in p.skeleton.getBodyNode(f"{leg}_foot").getShapeNodes() if s.hasCollisionAspect()][0]
        assert sn.getDynamicsAspect().getFrictionCoeff() in (0.6, 0.9)
        sn = [s for s in one.skeleton.getBodyNode(f"{leg}_foot").getShapeNodes() if s.hasCollisionAspect()][0]
        assert sn.getDynamicsAspect().getFrictionCoeff() >= 0.6


def test_box_on_terrain_sticks_below_and_slides_at_mu():
    """The terrain's Coulomb coefficient, measured: a box pushed along x sticks at 0.5 m g, slides at 0.7 m g with
    f_t = 0.6 f_n. (DART's friction is a pyramid in the contact's tangent basis: diagonally it holds up to 0.85.)"""
    import dartpy as dart

    out = {}
    for push in (0.5, 0.7):
        v, f = push_block([(dart.dynamics.BoxShape(np.array([0.1, 0.1, 0.04])), (0.0, 0.0, 0.0))], 10.0, 0.02, push,
                          300)
        out[push] = (v[3], abs(f[0]) / abs(f[2]))
    assert abs(out[0.5][0]) < 1e-6 and out[0.5][1] == pytest.approx(0.5, abs=1e-4)
    assert out[0.7][0] == pytest.approx(0.1 * 9.81 * 0.3, rel=1e-3) and out[0.7][1] == pytest.approx(0.6, abs=1e-4)


def test_robot_feet_hold_small_push_and_slide_under_large_one():
    results = {}
    for force in (0.1, 0.9):
        p = Plant()
        q0 = p.read("q").copy()
        for _ in range(300):
            p.set_input("tau", 400.0 * (q0 - p.read("q")) - 8.0 * p.read("dq"))
            p.step()
        x0 = p.read("foot_pos")[0::3].copy()
        p.push([force * p.mass * 9.81, 0.0, 0.0], 0.5)
        for _ in range(500):
            p.set_input("tau", 400.0 * (q0 - p.read("q")) - 8.0 * p.read("dq"))
            p.step()
        results[force] = np.abs(p.read("foot_pos")[0::3] - x0).max()
    assert results[0.1] < 1e-3
    assert results[0.9] > 0.05


def test_from_dict_round_trip_and_errors():
    spec = TerrainSpec.from_dict({"kind": "random", "seed": 5, "max_height": 0.01, "density": 0.5})
    assert spec == TerrainSpec.random(seed=5, max_height=0.01, density=0.5)
    assert TerrainSpec.from_dict(spec.to_dict()) == spec
    assert TerrainSpec.from_dict({"kind": "paper", "direction": -1}) == TerrainSpec.paper(direction=-1)
    assert TerrainSpec.from_dict({"kind": "flat"}).boxes() == []
    for bad, field in [({"kind": "hills"}, "kind"), ({"kind": "flat", "radus": 1}, "radus"),
                       ({"kind": "paper", "direction": 0}, "direction"), ({"kind": "random", "seed": 1.5}, "seed"),
                       ({"kind": "random", "max_height": "high"}, "max_height"),
                       ({"kind": "random", "density": -1}, "density"),
                       ({"kind": "paper", "radius": 30}, "ground_size")]:
        with pytest.raises(ValueError, match=field):
            TerrainSpec.from_dict(bad)
    with pytest.raises(ValueError, match="mapping"):
        TerrainSpec.from_dict(["flat"])
