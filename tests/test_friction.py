"""Ground friction measured against its setting (issue 17): single bodies, the robot with rigid legs, a slope,
and the robot on its PD legs (the known shortfall, see the README's "Friction")."""

from __future__ import annotations

import math

import dartpy as dart
import numpy as np
import pytest
from dart_blocks import push_block

from quadturn.plant import Plant, TerrainSpec

MU = 0.6


def _rigid_four_feet(mu: float = MU) -> float:
    """F_t / F_n of one rigid body on four 2 cm sphere feet (the robot's footprint) pushed at 0.9 m g along x."""
    feet = [(dart.dynamics.SphereShape(0.02), (x, y, -0.3)) for x, y in ((0.3, 0.175), (0.3, -0.175),
                                                                          (-0.3, 0.175), (-0.3, -0.175))]
    _, f = push_block(feet, 24.0, 0.32, 0.9, 600, TerrainSpec.flat(friction=mu))
    return float(math.hypot(f[0], f[1]) / abs(f[2]))


def _lock_legs(p: Plant) -> None:
    for j in range(p.skeleton.getNumJoints()):
        joint = p.skeleton.getJoint(j)
        if joint.getNumDofs() == 1:
            joint.setActuatorType(dart.dynamics.ActuatorType.LOCKED)


def _robot_slide(locked: bool, mu: float = MU) -> float:
    """Median whole-robot F_t / F_n while pushed to sliding (0.9 m g along x), legs locked or on joint PD."""
    p = Plant(terrain=TerrainSpec.flat(friction=mu), native=False)
    q0 = p.read("q").copy()
    if locked:
        _lock_legs(p)

    def hold():
        if not locked:
            p.set_tau(400.0 * (q0 - p.read("q")) - 8.0 * p.read("dq"))

    for _ in range(300):
        hold()
        p.step()
    p.push([0.9 * p.mass * 9.81, 0.0, 0.0], 1.0)
    ratio = []
    for k in range(700):
        hold()
        p.step()
        if k > 300:
            ratio.append(p.read("f_t").sum() / p.read("f_n").sum())
    assert p.read("contact").sum() == 4 and p.read("vel")[0] > 0.5  # sliding on four feet
    return float(np.median(ratio))


def test_rigid_bodies_slide_at_the_set_coefficient():
    assert _rigid_four_feet() == pytest.approx(MU, rel=0.03)
    assert _rigid_four_feet(0.3) == pytest.approx(0.3, rel=0.03)


def test_robot_with_rigid_legs_slides_at_the_set_coefficient():
    assert _robot_slide(locked=True) == pytest.approx(MU, rel=0.03)


@pytest.mark.xfail(strict=True, reason="on its PD legs the robot slides at F_t/F_n = 0.42 (README, Friction)")
def test_robot_on_pd_legs_slides_at_the_set_coefficient():
    assert _robot_slide(locked=False) == pytest.approx(MU, rel=0.03)


def _on_a_slope(degrees: float, terrain: TerrainSpec) -> float:
    """How far (m) the rigid-legged robot moves along x in 1 s once gravity is tilted by ``degrees``."""
    p = Plant(terrain=terrain, native=False)
    _lock_legs(p)
    th = math.radians(degrees)
    for _ in range(200):
        p.step()
    x0 = p.read("pos")[0]
    p.world.setGravity(np.array([9.81 * math.sin(th), 0.0, -9.81 * math.cos(th)]))
    for _ in range(1000):
        p.step()
    return float(p.read("pos")[0] - x0)


@pytest.mark.parametrize("degrees,slides", [(math.degrees(math.atan(MU)) - 1.5, False),
                                            (math.degrees(math.atan(MU)) + 1.5, True)])
def test_robot_on_a_slope_slides_at_atan_mu(degrees, slides):
    """Gravity tilted by the slope angle: the rigid-legged robot holds below atan(0.6) = 31.0 deg, slides above."""
    moved = _on_a_slope(degrees, TerrainSpec.flat())
    assert (moved > 0.05) if slides else (abs(moved) < 1e-3), moved


# Opt-in static/dynamic friction (terrain.friction_static). The pair tested is 0.6 / 0.4: the locked robot (trunk
# origin 0.38 m above 0.3 m half wheelbase) tips before it slides at the paper's 0.9, and DART's contacts on it
# reach past 0.6 under the >= 0.9 m g pushes that 0.9 needs (README, "Static and dynamic friction").
MU_S, MU_D = 0.6, 0.4


def _pushed_at_the_feet(frac: float, native: bool = False) -> tuple[float, float, Plant]:
    """The rigid-legged robot on the static/dynamic pair, settled, then pushed along x at ``frac`` m g split over
    its four feet (no tipping moment): (distance moved, median F_t / F_n over the last 400 steps, the plant)."""
    p = Plant(terrain=TerrainSpec.flat(friction=MU_D, friction_static=MU_S), native=native)
    _lock_legs(p)
    for _ in range(300):
        p.step()
    x0 = p.read("pos")[0]
    f = np.array([frac * p.mass * 9.81 / 4, 0.0, 0.0])
    ratio = []
    for k in range(700):
        for bn in p._feet:
            bn.setExtForce(f)
        p.step()
        if k >= 300:
            ratio.append(p.read("f_t").sum() / p.read("f_n").sum())
    return float(p.read("pos")[0] - x0), float(np.median(ratio)), p


def test_static_friction_holds_below_mu_s_m_g():
    moved, ratio, p = _pushed_at_the_feet(0.95 * MU_S)
    assert abs(moved) < 1e-4 and ratio == pytest.approx(0.95 * MU_S, rel=1e-6)
    assert p.static_friction and (p.foot_friction == MU_S).all() and (p.foot_slip < 1e-3).all()


def test_above_mu_s_m_g_it_slides_at_mu_d():
    moved, ratio, p = _pushed_at_the_feet(1.05 * MU_S)
    assert moved > 0.1 and ratio == pytest.approx(MU_D, rel=0.03)
    assert (p.foot_friction == MU_D).all() and (p.foot_slip > 0.1).all()


@pytest.mark.parametrize("degrees,slides", [(math.degrees(math.atan(MU_S)) - 1.5, False),
                                            (math.degrees(math.atan(MU_S)) + 1.5, True)])
def test_on_a_slope_the_static_coefficient_decides(degrees, slides):
    """The rigid-legged robot holds below atan(mu_s) = 31.0 deg (above atan(mu_d) = 21.8 deg) and slides above."""
    moved = _on_a_slope(degrees, TerrainSpec.flat(friction=MU_D, friction_static=MU_S))
    assert (moved > 0.05) if slides else (abs(moved) < 1e-3), moved


def test_both_backends_give_the_same_bytes_with_static_friction():
    """Stick, break away and slide: the C step and the Python reference agree bit for bit, coefficients too."""
    from quadturn.plant import plant as plant_module

    if plant_module.native_self_test() or plant_module.native_friction_self_test():
        pytest.skip("no native plant here")
    runs = []
    for native in (False, True):
        p = Plant(terrain=TerrainSpec.flat(friction=MU_D, friction_static=MU_S), native=native)
        assert p.native is native
        q0 = p.read("q").copy()
        out = []
        for k in range(900):
            if k == 300:
                p.push([0.5 * p.mass * 9.81, 0.0, 0.0], 0.3)
            p.set_tau(400.0 * (q0 - p.read("q")) - 8.0 * p.read("dq"))
            p.step()
            out.append(np.concatenate([p.outputs, p.foot_friction, p.foot_slip]))
        runs.append(np.array(out))
    assert set(runs[0][:, -8:-4].ravel()) == {MU_S, MU_D}  # both coefficients were used
    assert runs[0].tobytes() == runs[1].tobytes()


def test_friction_static_is_checked():
    from quadturn.plant.terrain import TerrainError

    for bad in (0.5, 0.0, -1.0, math.inf, math.nan, 10.5):
        with pytest.raises(TerrainError, match="terrain.friction_static"):
            TerrainSpec.from_dict({"kind": "flat", "friction": 0.6, "friction_static": bad})
    assert "friction_static" not in TerrainSpec.flat().to_dict()
    assert TerrainSpec.from_dict({"friction_static": 0.9}).to_dict()["friction_static"] == 0.9
