"""Acceptance tests of the DART plant (issue 4): physics, sensors, actuation, status and state."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadturn.plant import DETECTORS, SIGNALS, Plant, PlantStatus, TerrainSpec
from quadturn.plant.contact import get_contact_parameters
from quadturn.robot import LEGS, default, joint_names

G = 9.81
KP, KD = 400.0, 8.0


def pd(plant: Plant, q_ref: np.ndarray) -> np.ndarray:
    return KP * (q_ref - plant.read("q")) - KD * plant.read("dq")


def hold(plant: Plant, q_ref: np.ndarray, seconds: float, each=None) -> PlantStatus:
    status = PlantStatus.OK
    for _ in range(int(round(seconds / plant.time_step))):
        plant.set_input("tau", pd(plant, q_ref))
        status = plant.step()
        if each is not None:
            each(plant, status)
    return status


def test_signal_layout_matches_contract():
    p = Plant()
    sizes = {"pos": 3, "rpy": 3, "rpy_rate": 3, "vel": 3, "omega": 3, "q": 12, "dq": 12, "f_n": 4, "f_t": 4,
             "contact": 4, "foot_pos": 12, "tau": 12, "slip": 4}
    assert {k: v[0] for k, v in SIGNALS.items()} == sizes
    assert list(SIGNALS) == list(sizes)
    assert p.outputs.dtype == np.float64 and p.outputs.size == sum(sizes.values())
    assert p.INPUTS["tau"][0] == 12
    for name, sl in p.slices.items():
        assert sl.stop - sl.start == sizes[name]
    before = p.outputs
    p.step()
    assert p.outputs is before  # refreshed in place
    assert p.mass == pytest.approx(default().total_mass)
    assert p.world.getDeactivationOptions().mEnabled is False  # DART must never put the robot to sleep


def test_default_pose_feet_touch_and_joint_order():
    r = default()
    q0 = np.array([0.05, 0.5, -1.0, -0.05, 0.6, -1.2, 0.1, 0.7, -1.4, -0.1, 0.55, -1.1])
    p = Plant(q0=q0)
    np.testing.assert_array_equal(p.read("q"), q0)  # quadturn order in, quadturn order out
    feet = p.read("foot_pos").reshape(4, 3)
    assert feet[:, 2].min() == pytest.approx(r.foot_radius, abs=1e-12)  # lowest foot just touches z = 0
    for i, leg in enumerate(LEGS):
        assert np.sign(feet[i, 0]) == (1 if leg.endswith("F") else -1)
        assert np.sign(feet[i, 1]) == (1 if leg.startswith("L") else -1)
    d = Plant()
    np.testing.assert_allclose(d.read("q")[1::3], math.acos(0.36 / (r.thigh + r.shank)))
    np.testing.assert_allclose(d.read("q")[2::3], -2 * math.acos(0.36 / (r.thigh + r.shank)))
    assert d.read("pos")[2] == pytest.approx(0.36 + r.foot_radius)
    np.testing.assert_allclose(d.read("foot_pos").reshape(4, 3)[:, 0], [0.3, 0.3, -0.3, -0.3], atol=1e-12)


def test_standing_pd_5s_no_drift_and_weight_balance():
    p = Plant()
    q0 = p.read("q").copy()
    hold(p, q0, 1.0)  # settle the PD sag
    pos1, feet1 = p.read("pos").copy(), p.read("foot_pos").copy()
    ratios, statuses = [], set()

    def each(pl, st):
        statuses.add(st)
        ratios.append(pl.read("f_n").sum() / (pl.mass * G))

    hold(p, q0, 4.0, each)
    assert statuses == {PlantStatus.OK}
    assert p.time == pytest.approx(5.0)
    # bounds: trunk xy drift < 1 mm and height change < 1 mm over 4 s after settling; feet slip < 0.5 mm
    assert np.hypot(*(p.read("pos")[:2] - pos1[:2])) < 1e-3
    assert abs(p.read("pos")[2] - pos1[2]) < 1e-3
    assert np.abs(p.read("foot_pos") - feet1).max() < 5e-4
    ratios = np.array(ratios)
    assert np.all(np.abs(ratios - 1) < 0.02), (ratios.min(), ratios.max())
    np.testing.assert_array_equal(p.read("contact"), 1.0)
    assert np.all(p.read("f_t") < 0.6 * p.read("f_n"))  # inside the friction cone
    assert np.abs(p.read("rpy")[:2]).max() < 0.01


def test_drop_5cm_settles_with_small_penetration():
    z0 = Plant().read("pos")[2]
    p = Plant(base_xyz=[0.0, 0.0, z0 + 0.05])
    q0 = p.read("q").copy()
    r = p.robot.foot_radius
    pen, impact = [], []

    def each(pl, st):
        assert st == PlantStatus.OK
        pen.append(r - pl.read("foot_pos")[2::3].min())
        impact.append(pl.read("contact").sum())

    hold(p, q0, 2.0, each)
    pen = np.array(pen)
    assert max(impact) == 4 and impact[0] == 0  # starts in the air, lands on all feet
    # tolerance: one step at the ~1 m/s impact speed (1 mm) + 50 %; settled < 10 µm
    assert pen.max() < 1.5e-3
    assert pen[-200:].max() < 1e-5
    assert np.abs(p.read("vel")).max() < 5e-3
    assert abs(p.read("f_n").sum() / (p.mass * G) - 1) < 0.02
    depth = max(c.penetrationDepth for c in p.world.getLastCollisionResult().getContacts())
    assert depth < 1e-5  # DART's own measure agrees


def test_contact_parameters_from_paper_ground():
    p = Plant()
    c = get_contact_parameters()
    assert c.erp == pytest.approx(1e-3 * 2e6 / (1e-3 * 2e6 + 1e3))
    assert c == p._cparams


def test_velocity_frames_and_rpy_rates_by_finite_difference():
    p = Plant(base_xyz=[0.0, 0.0, 2.0], yaw0=0.4)  # in the air: no contact
    v = np.zeros(18)
    v[0:3] = (0.3, -0.2, 0.5)  # DART FreeJoint: world angular velocity, then world linear velocity
    v[3:6] = (0.4, -0.1, 0.2)
    p.skeleton.setVelocities(v)
    p.step()
    out0 = {k: p.read(k).copy() for k in ("pos", "rpy", "vel", "omega", "rpy_rate")}
    p.step()
    h = p.time_step
    # DART integrates semi-implicitly: x_{n+1} = x_n + h v_{n+1}
    np.testing.assert_allclose((p.read("pos") - out0["pos"]) / h, p.read("vel"), atol=1e-9)
    np.testing.assert_allclose((p.read("rpy") - out0["rpy"]) / h, (out0["rpy_rate"] + p.read("rpy_rate")) / 2,
                               atol=1e-3)
    assert np.abs(p.read("rpy_rate") - p.read("omega")).max() > 0.05  # the rates are not just omega
    T = p.skeleton.getBodyNode("trunk")
    np.testing.assert_allclose(p.read("omega"), T.getAngularVelocity(), atol=1e-12)
    np.testing.assert_allclose(p.read("vel"), T.getLinearVelocity(), atol=1e-12)
    assert np.all(p.read("contact") == 0) and np.all(p.read("f_n") == 0)


def test_rpy_convention():
    p = Plant(base_xyz=[0.0, 0.0, 1.0], yaw0=0.3)
    np.testing.assert_allclose(p.read("rpy"), [0.0, 0.0, 0.3], atol=1e-12)
    pos = p.skeleton.getPositions()
    pos[0:3] = (0.1, 0.0, 0.0)  # rotation about +x
    p.skeleton.setPositions(pos)
    p.step()
    feet = p.read("foot_pos").reshape(4, 3)
    assert p.read("rpy")[0] == pytest.approx(0.1, abs=1e-4)
    assert feet[0, 2] > feet[1, 2]  # +roll: left side up, right side down
    pos[0:3] = (0.0, 0.1, 0.0)
    p.skeleton.setPositions(pos)
    p.step()
    feet = p.read("foot_pos").reshape(4, 3)
    assert p.read("rpy")[1] == pytest.approx(0.1, abs=1e-4)
    assert feet[0, 2] < feet[2, 2]  # +pitch: nose down


def test_torques_saturated_at_effort_limits_and_mapped_by_name():
    p = Plant(base_xyz=[0.0, 0.0, 3.0])
    lim = np.array(default().effort_limit)
    p.set_input("tau", np.full(12, 1e4))
    np.testing.assert_array_equal(p.read("tau"), lim)
    p.set_input("tau", np.full(12, -1e4))
    np.testing.assert_array_equal(p.read("tau"), -lim)
    # a torque on one joint moves that joint (by name, DART's DOF order differs)
    names = joint_names()
    k = names.index("LH_knee")
    tau = np.zeros(12)
    tau[k] = 5.0
    p.set_input("tau", tau)
    for _ in range(20):
        p.step()
    dq = p.read("dq")
    assert dq[k] > 1.0
    assert np.abs(np.delete(dq, [k, names.index("LH_hip_pitch")])).max() < 0.2 * dq[k]
    np.testing.assert_array_equal(p.read("tau"), tau)  # held until set again


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_torque_refused_naming_the_joint(bad):
    p = Plant()
    p.set_input("tau", np.ones(12))
    tau = np.zeros(12)
    tau[7] = bad
    with pytest.raises(ValueError, match=joint_names()[7]):
        p.set_input("tau", tau)
    np.testing.assert_array_equal(p.read("tau"), 1.0)  # the held input is unchanged
    with pytest.raises(ValueError, match="12"):
        p.set_input("tau", np.zeros(11))
    with pytest.raises(ValueError, match="unknown input"):
        p.set_input("torque", np.zeros(12))
    p.set_input("tau", np.full(12, 1e200))  # huge but finite: saturated, not refused
    np.testing.assert_array_equal(p.read("tau"), default().effort_limit)


@pytest.mark.parametrize("detector", list(DETECTORS))
def test_save_step_restore_step_bitwise(detector):
    """Every detector replays a restored state bit for bit with the default contact (NSGS), but FCL, whose contact
    points differ at 1e-15 between restores, which NSGS's iterations grow to 1e-4 (docs/background/fidelity.md,
    Detectors): FCL is checked with Dantzig, where they stay below 1e-9."""
    solver = "dantzig" if detector == "fcl" else "nsgs"
    p = Plant(terrain=TerrainSpec.paper(contact_solver=solver), detector=detector)
    q0 = p.read("q").copy()
    hold(p, q0, 0.2)
    p.push([30.0, -20.0, 0.0], 0.05)
    snap = p.save_state()

    def run():
        rows = []
        for i in range(150):
            p.set_input("tau", pd(p, q0) + 2.0 * math.sin(0.1 * i))
            p.step()
            rows.append(np.r_[p.outputs, p.skeleton.getPositions(), p.skeleton.getVelocities(), p.time])
        return np.array(rows)

    a = run()
    p.restore_state(snap)
    np.testing.assert_array_equal(p.outputs, snap.outputs)
    b = run()
    if detector == "fcl":
        # FCL is not bitwise repeatable even between two restores (contact points differ at 1e-15); documented
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    else:
        assert np.array_equal(a, b)  # bitwise, push included
    assert not np.array_equal(a[0], a[-1])


def test_push_changes_momentum_by_impulse():
    p = Plant(base_xyz=[0.0, 0.0, 5.0])
    v0 = p.skeleton.getCOMLinearVelocity().copy()
    p.push([24.0, -12.0, 0.0], 0.1)
    for _ in range(100):
        p.step()
    dv = p.skeleton.getCOMLinearVelocity() - v0
    np.testing.assert_allclose(dv[:2] * p.mass, [2.4, -1.2], rtol=1e-4)
    for _ in range(50):  # push over: horizontal momentum conserved
        p.step()
    np.testing.assert_allclose((p.skeleton.getCOMLinearVelocity() - v0)[:2] * p.mass, [2.4, -1.2], rtol=1e-4)


def test_tip_over_reports_fell_not_exception():
    p = Plant()
    q0 = p.read("q").copy()
    p.push([0.0, 600.0, 0.0], 0.15)
    seen = []
    hold(p, q0, 1.5, lambda pl, st: seen.append(st))
    assert PlantStatus.FELL in seen
    assert seen[0] == PlantStatus.OK


def test_trunk_touching_ground_is_a_fall():
    p = Plant(fall_height=-1.0, fall_angle=10.0)  # only the trunk-contact criterion remains
    seen = []
    for _ in range(1500):  # no torque: the legs fold and the trunk lands
        seen.append(p.step())
    assert seen[0] == PlantStatus.OK and seen[-1] == PlantStatus.FELL
    q = Plant(fall_height=-1.0, fall_angle=10.0, fall_on_trunk_contact=False)
    assert all(q.step() == PlantStatus.OK for _ in range(1500))


def test_nan_state_reports_diverged_and_restore_recovers():
    p = Plant()
    snap = p.save_state()
    v = p.skeleton.getVelocities()
    v[8] = math.nan
    p.skeleton.setVelocities(v)
    assert p.step() == PlantStatus.DIVERGED
    t = p.time
    assert p.step() == PlantStatus.DIVERGED  # latched, DART not stepped again
    assert p.time == t
    assert np.isnan(p.read("pos")).all()
    p.restore_state(snap)
    assert p.step() == PlantStatus.OK


def test_bad_arguments():
    with pytest.raises(ValueError, match="detector"):
        Plant(detector="physx")
    with pytest.raises(ValueError, match="q0"):
        Plant(q0=np.zeros(11))
    with pytest.raises(ValueError, match="LF_knee"):
        Plant(q0=np.tile([0.0, 0.5, 0.5], 4))
    with pytest.raises(ValueError, match="time_step"):
        Plant(time_step=0.0)
    with pytest.raises(ValueError, match="radius"):
        Plant(terrain={"kind": "paper", "radius": -1})
