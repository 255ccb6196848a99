"""Ground friction measured against its setting (issues 17 and 26). The default contact is the paper's: DART's NSGS
solver (cold-started every step, so that it replays) with the static/dynamic pair 0.9 / 0.6: the robot holds below
0.9 m g, slides at 0.6, sticks and slips, on rigid and on PD legs, and resumes byte for byte. Dantzig
(``contact_solver: dantzig``, the solver of the tables before issue 26) keeps its own tests, with one coefficient
0.6 as those tables had it: single bodies, the slope, and the robot on its PD legs, whose shortfall (0.42 for 0.6)
is its friction bound, taken from the frictionless normal forces (docs/background/fidelity.md, Friction). Last,
the contact's stiffness."""

from __future__ import annotations

import math

import dartpy as dart
import numpy as np
import pytest
from dart_blocks import push_block, use_iterative_lcp

from quadturn.plant import Plant, TerrainSpec

MU_S, MU = 0.9, 0.6
"""The paper's static and dynamic coefficients."""
DEFAULT = TerrainSpec.flat()
"""Flat ground as shipped: the paper's pair with NSGS (test_the_default_is_the_papers_contact)."""
DANTZIG = TerrainSpec.flat(contact_solver="dantzig", friction_static=None)
"""The contact of the tables before issue 26: DART's Dantzig solver, one coefficient 0.6."""


def test_the_default_is_the_papers_contact():
    """Every terrain kind, a scenario that names no contact, and the plant default to NSGS with the paper's 0.9 / 0.6
    (the to_dict of a default spec lists them)."""
    from quadturn import scenario

    for spec in (DEFAULT, TerrainSpec.paper(), TerrainSpec.random(), TerrainSpec()):
        assert (spec.contact_solver, spec.friction_static, spec.friction) == ("nsgs", MU_S, MU)
        assert {k: spec.to_dict()[k] for k in ("contact_solver", "friction_static", "friction")} == \
            {"contact_solver": "nsgs", "friction_static": MU_S, "friction": MU}
    assert TerrainSpec.from_dict(scenario.from_dict({"duration": 1.0}).terrain) == DEFAULT
    p = Plant(native=False)
    assert p.contact_solver == "nsgs" and p.static_friction
    p = Plant(DANTZIG, native=False)
    assert p.contact_solver == "dantzig" and not p.static_friction


def _rigid_four_feet(mu: float = MU) -> float:
    """F_t / F_n of one rigid body on four 2 cm sphere feet (the robot's footprint) pushed at 0.9 m g along x, in a
    bare DART world (Dantzig, one coefficient)."""
    feet = [(dart.dynamics.SphereShape(0.02), (x, y, -0.3)) for x, y in ((0.3, 0.175), (0.3, -0.175),
                                                                          (-0.3, 0.175), (-0.3, -0.175))]
    _, f = push_block(feet, 24.0, 0.32, 0.9, 600, TerrainSpec.flat(friction=mu, friction_static=None))
    return float(math.hypot(f[0], f[1]) / abs(f[2]))


def _lock_legs(p: Plant) -> None:
    for j in range(p.skeleton.getNumJoints()):
        joint = p.skeleton.getJoint(j)
        if joint.getNumDofs() == 1:
            joint.setActuatorType(dart.dynamics.ActuatorType.LOCKED)


def _held(p: Plant, locked: bool):
    """Lock the robot's legs (the hold then does nothing) or hold them on joint PD 400/8 N·m/rad at their pose now:
    the hold, to call before every step."""
    q0 = p.read("q").copy()
    if locked:
        _lock_legs(p)

    def hold():
        if not locked:
            p.set_tau(400.0 * (q0 - p.read("q")) - 8.0 * p.read("dq"))

    return hold


def _pushed_robot(locked: bool, terrain: TerrainSpec = DANTZIG, lcp: str | None = None, native: bool = False):
    """The robot on flat ground (legs locked or on joint PD 400/8 N·m/rad), settled for 300 steps and then pushed at
    the trunk with 0.9 m g along x for 700: (plant, hold, the per-step medians over the last 400 steps of
    sum f_t / sum f_n and of the horizontal ground force from the momentum change / m g). ``lcp``: an iterative
    solver (dart_blocks.use_iterative_lcp) instead of DART's Dantzig. With a static coefficient (the default
    terrain) the trunk is set sliding at 0.5 m/s when the push starts: 0.9 m g at the trunk would tip the standing
    robot (at about 0.79 m g) before the feet break away."""
    p = Plant(terrain=terrain, native=native)
    if lcp:
        use_iterative_lcp(p.world, lcp)
    hold = _held(p, locked)
    for _ in range(300):
        hold()
        p.step()
    if terrain.friction_static is not None:
        v = p.skeleton.getVelocities()
        v[3] = 0.5  # the FreeJoint's world linear velocity along x: every body moves with it
        p.skeleton.setVelocities(v)
    push = 0.9 * p.mass * 9.81
    p.push([push, 0.0, 0.0], 1.0)
    ratio, ground = [], []
    for k in range(700):
        v0 = p.skeleton.getCOMLinearVelocity()[0]
        hold()
        p.step()
        if k > 300:
            ratio.append(p.read("f_t").sum() / p.read("f_n").sum())
            ground.append((push - p.mass * (p.skeleton.getCOMLinearVelocity()[0] - v0) / p.time_step) / (p.mass * 9.81))
    assert p.read("contact").sum() == 4 and p.read("vel")[0] > 0.5  # sliding on four feet
    return p, hold, float(np.median(ratio)), float(np.median(ground))


def _terrain_friction(p: Plant, mu: float) -> None:
    for b in range(p.terrain.skeleton.getNumBodyNodes()):
        for sn in p.terrain.skeleton.getBodyNode(b).getShapeNodes():
            if sn.getDynamicsAspect() is not None:
                sn.getDynamicsAspect().setFrictionCoeff(mu)


def _foot_forces(p: Plant) -> np.ndarray:
    """Per foot, the world-frame force the terrain puts on it in the last step (4 x 3), from DART's contacts."""
    out = np.zeros((4, 3))
    for c in p.world.getLastCollisionResult().getContacts():
        for sign, obj in ((1.0, c.collisionObject1), (-1.0, c.collisionObject2)):
            name = obj.getShapeFrame().getName()
            for b, foot in enumerate(p._feet):
                if name.startswith(foot.getName() + "_"):
                    out[b] += sign * c.force
    return out


def _with_and_without_friction(p: Plant, before_step, mu: float = MU) -> tuple[np.ndarray, np.ndarray]:
    """From the plant's current state, one step with the terrain frictionless and (restored) the real one:
    (per-foot normal force of the frictionless step, per-foot force of the real step). ``before_step`` sets the
    step's inputs (a DART step clears external forces, which save_state does not hold)."""
    s = p.save_state()
    _terrain_friction(p, 0.0)
    before_step()
    p.step()
    normal0 = _foot_forces(p)[:, 2]
    p.restore_state(s)
    _terrain_friction(p, mu)
    before_step()
    p.step()
    return normal0, _foot_forces(p)


def test_rigid_bodies_slide_at_the_set_coefficient():
    assert _rigid_four_feet() == pytest.approx(MU, rel=0.03)
    assert _rigid_four_feet(0.3) == pytest.approx(0.3, rel=0.03)


@pytest.mark.parametrize("terrain", [DEFAULT, DANTZIG], ids=["default", "dantzig"])
def test_robot_with_rigid_legs_slides_at_the_set_coefficient(terrain):
    assert _pushed_robot(locked=True, terrain=terrain)[2] == pytest.approx(MU, rel=0.03)


@pytest.mark.parametrize("native", [False, True], ids=["python", "native"])
def test_robot_on_pd_legs_slides_at_the_set_coefficient(native):
    """The default contact (DART's NSGS, Coulomb cone, cold-started every step; the feet sliding take the pair's
    dynamic 0.6): the ground force from the momentum change and the contacts' sum f_t / sum f_n are the set 0.6
    within 3 % (measured: 0.600 and 0.600), and each sliding foot's force lies on its cone. Dantzig gives 0.42
    (the tests below)."""
    from quadturn.plant import plant as plant_module

    if native and plant_module.native_nsgs_self_test():
        pytest.skip("no native plant here")
    p, hold, ratio, ground = _pushed_robot(locked=False, terrain=DEFAULT, native=native)
    assert p.contact_solver == "nsgs" and p.static_friction and p.native is native
    assert (p.foot_friction == MU).all()
    assert ground == pytest.approx(MU, rel=0.03) and ratio == pytest.approx(MU, rel=0.03)
    assert ground == pytest.approx(MU, abs=0.002) and ratio == pytest.approx(MU, abs=0.002)
    hold()
    p.step()
    f = _foot_forces(p)
    np.testing.assert_allclose(np.hypot(f[:, 0], f[:, 1]), MU * f[:, 2], rtol=2e-3)


def test_the_short_friction_on_pd_legs_is_real_not_a_reporting_artefact():
    """With Dantzig, the ground force from the robot's momentum change equals the contacts' reported forces (the
    only other horizontal force is the push): the robot really slides at 0.42, and carries its weight."""
    p, hold, ratio, ground = _pushed_robot(locked=False)
    assert ground == pytest.approx(0.422, abs=0.005) and ratio == pytest.approx(0.431, abs=0.005)
    v0 = p.skeleton.getCOMLinearVelocity().copy()
    hold()
    p.step()
    momentum = p.mass * (p.skeleton.getCOMLinearVelocity() - v0) / p.time_step
    reported = _foot_forces(p).sum(axis=0)
    push, weight = 0.9 * p.mass * 9.81, p.mass * 9.81
    assert momentum[0] - push == pytest.approx(reported[0], rel=1e-3)
    assert momentum[2] + weight == pytest.approx(reported[2], rel=1e-3)
    assert reported[2] == pytest.approx(weight, rel=1e-3)
    assert reported[2] == pytest.approx(p.read("f_n").sum(), rel=1e-12)


def test_dantzig_bounds_each_foots_friction_by_its_frictionless_normal_force():
    """The cause: a sliding foot's friction is mu times the normal force the same step gives without friction (DART's
    Dantzig solver, ODE's dSolveLCP, sets the friction bounds once, from the normals it solved first), and on the PD
    legs the friction presses the feet into the ground, so the final normals are larger by about 1 / 0.70."""
    p, hold, _, _ = _pushed_robot(locked=False)
    normal0, f = _with_and_without_friction(p, hold)
    np.testing.assert_allclose(-f[:, 0], MU * normal0, rtol=1e-9)
    assert normal0.sum() / f[:, 2].sum() == pytest.approx(0.703, abs=0.005)
    assert (np.abs(f[:, 1]) < MU * normal0).all()  # sideways the feet stick (the box's other row)


def test_on_the_rigid_robot_pushed_at_its_feet_the_same_bound_gives_more_than_mu():
    """Pushed at its feet, the locked robot's frictionless normals load two feet only: those two carry friction
    mu times that load, the other two none, so sum f_t / sum f_n exceeds mu (docs/background/fidelity.md, Static
    and dynamic friction)."""
    p = Plant(terrain=DANTZIG, native=False)
    _lock_legs(p)
    for _ in range(300):
        p.step()
    f = np.array([1.2 * p.mass * 9.81 / 4, 0.0, 0.0])

    def push():
        for bn in p._feet:
            bn.setExtForce(f)

    for _ in range(300):
        push()
        p.step()
    normal0, forces = _with_and_without_friction(p, push)
    loaded = normal0 > 0
    assert loaded.sum() == 2 and (forces[:, 2] > 10.0).all()
    np.testing.assert_allclose(-forces[:, 0], MU * normal0, rtol=1e-9, atol=1e-9)
    ratio = -forces[:, 0].sum() / forces[:, 2].sum()
    assert ratio == pytest.approx(MU * normal0.sum() / forces[:, 2].sum(), rel=1e-9)
    assert ratio == pytest.approx(0.7365, abs=0.002)


@pytest.mark.parametrize("lcp", ["pgs", "nsgs"])
def test_solvers_that_bound_by_the_current_normal_slide_at_mu(lcp):
    """DART's iterative solvers (PGS; NSGS with a Coulomb cone) bound each foot's friction by its final normal: the
    robot on its PD legs then slides at the set coefficient (in a plant set up with Dantzig and one coefficient,
    its solver swapped without the plant's cold start)."""
    p, hold, ratio, ground = _pushed_robot(locked=False, lcp=lcp)
    assert ground == pytest.approx(MU, rel=0.01)
    assert ratio == pytest.approx(MU, rel=0.015)  # the box's sideways row adds to f_t with PGS (0.606)
    hold()
    p.step()
    f = _foot_forces(p)
    np.testing.assert_allclose(np.hypot(f[:, 0], f[:, 1]) if lcp == "nsgs" else -f[:, 0], MU * f[:, 2], rtol=2e-3)


def _replays(lcp: str | None, terrain: TerrainSpec = DANTZIG) -> bool:
    """Whether 100 steps of the robot on PD legs (a varying torque) replay bit for bit after restore_state."""
    p = Plant(terrain, native=False)
    if lcp:
        use_iterative_lcp(p.world, lcp)
    q0 = p.read("q").copy()

    def run(k0: int) -> list[bytes]:
        out = []
        for k in range(k0, k0 + 100):
            p.set_tau(400.0 * (q0 - p.read("q")) - 8.0 * p.read("dq") + 3.0 * np.sin(0.01 * k))
            p.step()
            out.append(p.outputs.tobytes())
        return out

    run(0)
    s = p.save_state()
    first = run(100)
    p.restore_state(s)
    return run(100) == first


def test_the_iterative_solvers_do_not_replay_unless_cold_started():
    """As DART sets them up, PGS and NSGS start from the contact impulses of the previous step (DART's contact
    warm start, kept per constraint solver), which save_state cannot hold, so a checkpoint would not replay; Dantzig
    replays bit for bit, and so does the plant's terrain.contact_solver: nsgs, which drops the warm start before
    every step: the default. (Should a DART update make the raw solvers replay, this fails: the cold start is then
    not needed.)"""
    assert _replays(None)
    assert not _replays("pgs") and not _replays("nsgs")
    assert _replays(None, DEFAULT)


def test_with_nsgs_a_step_depends_on_the_state_alone():
    """With the default contact, another plant with another history, restored to the same state, continues bit for
    bit (both backends): what a checkpoint resumed in a new process does."""
    from quadturn.plant import plant as plant_module

    natives = (False,) if plant_module.native_nsgs_self_test() else (False, True)
    terrain = DEFAULT

    def run(p: Plant, k0: int) -> bytes:
        out = []
        for k in range(k0, k0 + 300):
            if k == 350:
                p.push([0.4 * p.mass * 9.81, 0.0, 0.0], 0.2)
            p.set_tau(6.0 * np.sin(0.01 * k + np.arange(12.0)) - 8.0 * p.read("dq"))
            p.step()
            out.append(p.outputs.tobytes())
        return b"".join(out)

    for native in natives:
        a = Plant(terrain, native=native)
        run(a, 0)
        s = a.save_state()
        first = run(a, 300)
        b = Plant(terrain, native=native)
        for _ in range(40):
            b.set_tau(np.full(12, 2.0))
            b.step()
        b.restore_state(s)
        assert run(b, 300) == first, native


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


@pytest.mark.parametrize("solver", ["dantzig", "nsgs"])
@pytest.mark.parametrize("degrees,slides", [(math.degrees(math.atan(MU)) - 1.5, False),
                                            (math.degrees(math.atan(MU)) + 1.5, True)])
def test_robot_on_a_slope_slides_at_atan_mu(degrees, slides, solver):
    """Gravity tilted by the slope angle: with one coefficient 0.6 the rigid-legged robot holds below atan(0.6) =
    31.0 deg, slides above, with either contact solver (the default pair: below)."""
    moved = _on_a_slope(degrees, TerrainSpec.flat(contact_solver=solver, friction_static=None))
    assert (moved > 0.05) if slides else (abs(moved) < 1e-3), moved


# The paper's static/dynamic pair (terrain.friction_static 0.9, friction 0.6) with the NSGS solver: the default.
# The robot is crouched (feet 0.2 m below the hips, trunk origin 0.22 m up) so that it does not tip before it
# slides: standing (0.38 m) it tips at about 0.79 m g pushed at the trunk or on a 38 deg slope, before 0.9 m g
# or atan 0.9 = 42 deg. It is pushed at its feet, split over the four: no tipping moment.
MU_D = MU
CROUCH = 0.2
PAIR = DEFAULT


def _crouched(native: bool = False, locked: bool = True):
    """The crouched robot settled for 300 steps, legs locked (hold: nothing) or on joint PD 400/8: (plant, hold)."""
    p = Plant(terrain=PAIR, stance_height=CROUCH, native=native)
    assert p.static_friction and p.contact_solver == "nsgs"
    hold = _held(p, locked)
    for _ in range(300):
        hold()
        p.step()
    return p, hold


def _push_feet(p: Plant, frac: float, steps: int, hold=lambda: None) -> list[float]:
    """``steps`` steps pushed along x at ``frac`` m g split over the four feet: each step's sum f_t / sum f_n."""
    f = np.array([frac * p.mass * 9.81 / 4, 0.0, 0.0])
    ratio = []
    for _ in range(steps):
        hold()
        for bn in p._feet:
            bn.setExtForce(f)
        p.step()
        ratio.append(p.read("f_t").sum() / p.read("f_n").sum())
    return ratio


def test_static_friction_holds_below_mu_s_m_g():
    p, _ = _crouched()
    x0 = p.read("pos")[0]
    _push_feet(p, 0.95 * MU_S, 700)
    assert abs(p.read("pos")[0] - x0) < 1e-4
    assert (p.foot_friction == MU_S).all() and (p.foot_slip < 5e-3).all()


def test_on_pd_legs_static_friction_holds_up_to_the_load_transfer():
    """On its PD legs (400/8) the crouched robot pushed at its feet holds 0.8 m g, above mu_d m g (its feet static,
    moved 0.1 mm as the legs lean: measured 0.105 mm), but not 0.85: the legs pitch the trunk, the hind feet unload
    below the push they carry over 0.9, and it slides (docs/background/fidelity.md, Static and dynamic friction)."""
    for frac, holds in ((0.8, True), (0.85, False)):
        p, hold = _crouched(locked=False)
        feet = p.read("foot_pos")[0::3].copy()
        _push_feet(p, frac, 700, hold)
        moved = np.abs(p.read("foot_pos")[0::3] - feet).max()
        if holds:
            assert moved < 3e-4 and (p.foot_friction == MU_S).all(), moved
        else:
            assert moved > 0.1 and (p.foot_friction == MU_D).all(), moved


def test_above_mu_s_m_g_it_slides_at_mu_d():
    p, _ = _crouched()
    x0 = p.read("pos")[0]
    ratio = _push_feet(p, 1.05 * MU_S, 700)
    assert p.read("pos")[0] - x0 > 0.1 and float(np.median(ratio[300:])) == pytest.approx(MU_D, rel=0.03)
    assert (p.foot_friction == MU_D).all() and (p.foot_slip > 0.1).all()


def test_stick_slip():
    """Pushed past mu_s m g it breaks away; with the push lowered to 0.75 m g (between mu_d and mu_s) it keeps
    sliding at mu_d, accelerating by (0.75 - mu_d) g; lowered to 0.3 m g it stops and sticks again (static)."""
    p, _ = _crouched()
    _push_feet(p, 1.05 * MU_S, 200)
    v0 = p.read("vel")[0]
    ratio = _push_feet(p, 0.75, 300)
    assert float(np.median(ratio[50:])) == pytest.approx(MU_D, rel=0.03)
    assert (p.read("vel")[0] - v0) / 0.3 == pytest.approx((0.75 - MU_D) * 9.81, rel=0.05)
    _push_feet(p, 0.3, 1500)
    x0 = p.read("pos")[0]
    _push_feet(p, 0.3, 300)
    assert abs(p.read("pos")[0] - x0) < 1e-4 and (p.foot_friction == MU_S).all()


@pytest.mark.parametrize("degrees,slides", [(math.degrees(math.atan(MU_S)) - 1.5, False),
                                            (math.degrees(math.atan(MU_S)) + 1.5, True)])
def test_on_a_slope_the_static_coefficient_decides(degrees, slides):
    """The crouched rigid-legged robot holds below atan(mu_s) = 42.0 deg (above atan(mu_d) = 31.0 deg) and slides
    above."""
    p, _ = _crouched()
    th = math.radians(degrees)
    x0 = p.read("pos")[0]
    p.world.setGravity(np.array([9.81 * math.sin(th), 0.0, -9.81 * math.cos(th)]))
    for _ in range(1000):
        p.step()
    moved = float(p.read("pos")[0] - x0)
    assert (moved > 0.05) if slides else (abs(moved) < 1e-3), moved


def _stick_slip_run(p: Plant, k0: int, k1: int) -> bytes:
    out = []
    for k in range(k0, k1):
        frac = 0.0 if k < 300 else 1.05 * MU_S if k < 500 else 0.75 if k < 700 else 0.3
        f = np.array([frac * p.mass * 9.81 / 4, 0.0, 0.0])
        for bn in p._feet:
            bn.setExtForce(f)
        p.step()
        out.append(np.concatenate([p.outputs, p.foot_friction, p.foot_slip]).tobytes())
    return b"".join(out)


def test_both_backends_give_the_same_bytes_with_static_friction():
    """Stick, break away, slide and stick again: the C step and the Python reference agree bit for bit,
    coefficients too."""
    from quadturn.plant import plant as plant_module

    if plant_module.native_nsgs_self_test():
        pytest.skip("no native plant here")
    runs = []
    for native in (False, True):
        p = Plant(terrain=PAIR, stance_height=CROUCH, native=native)
        assert p.native is native
        _lock_legs(p)
        runs.append(_stick_slip_run(p, 0, 1200))
    table = np.frombuffer(runs[0]).reshape(1200, -1)
    assert set(table[:, -8:-4].ravel()) == {MU_S, MU_D}  # both coefficients were used
    assert runs[0] == runs[1]


@pytest.mark.slow
@pytest.mark.parametrize("at,state", [(250, "sticking"), (450, "sliding")])
def test_a_state_saved_while_sticking_or_sliding_resumes_byte_for_byte(at, state):
    """Another plant with another history, restored to a state saved while the feet stick (static) or slide
    (dynamic), continues bit for bit (both backends): what a checkpoint resumed in a new process does."""
    from quadturn.plant import plant as plant_module

    natives = (False,) if plant_module.native_nsgs_self_test() else (False, True)
    for native in natives:
        a = Plant(terrain=PAIR, stance_height=CROUCH, native=native)
        _lock_legs(a)
        _stick_slip_run(a, 0, at)
        assert (a.foot_friction == (MU_S if state == "sticking" else MU_D)).all()
        s = a.save_state()
        first = _stick_slip_run(a, at, 900)
        b = Plant(terrain=PAIR, stance_height=CROUCH, native=native)
        _lock_legs(b)
        _stick_slip_run(b, 300, 420)
        b.restore_state(s)
        assert _stick_slip_run(b, at, 900) == first, native


def test_friction_static_is_checked():
    from quadturn.plant.terrain import TerrainError

    for bad in (0.5, 0.0, -1.0, math.inf, math.nan, 10.5):
        with pytest.raises(TerrainError, match="terrain.friction_static"):
            TerrainSpec.from_dict({"kind": "flat", "friction": 0.6, "friction_static": bad})
    assert TerrainSpec.from_dict({"friction_static": None}).to_dict()["friction_static"] is None
    assert TerrainSpec.from_dict({"friction": 1.2, "friction_static": None}).friction_static is None
    assert not Plant(TerrainSpec.flat(friction_static=None), native=False).static_friction


def test_a_dynamic_coefficient_above_the_default_static_one_exits_2_saying_what_to_give(capsys, tmp_path):
    """``friction: 1.2`` alone is above the default static 0.9: the error names terrain.friction_static, says the 0.9
    is the default, the paper's static coefficient, and what to give instead."""
    from test_bad_input import _run

    _run(capsys, tmp_path, "terrain: {kind: flat, friction: 1.2}\n", "terrain.friction_static", "[friction = 1.2,",
         "got 0.9, the default: the paper's static coefficient 0.9", "give friction_static (at least friction) too",
         "or null for one coefficient")


# The contact solver through scenarios: checked, same bytes for the same seed, checkpoints resume.
def test_contact_solver_is_checked():
    from quadturn.plant.terrain import TerrainError

    for bad in ("pgs", "NSGS", "", 1, None, True):
        with pytest.raises(TerrainError, match="terrain.contact_solver"):
            TerrainSpec.from_dict({"kind": "flat", "contact_solver": bad})
    assert TerrainSpec.from_dict({"contact_solver": "dantzig"}).to_dict()["contact_solver"] == "dantzig"
    dantzig = Plant(TerrainSpec.from_dict({"contact_solver": "dantzig"}), native=False)
    assert dantzig.contact_solver == "dantzig" and dantzig.static_friction  # Dantzig with the pair: allowed


@pytest.mark.parametrize("text,words", [("terrain: {kind: flat, contact_solver: pgs}\n", ("'dantzig'", "'nsgs'")),
                                        ("terrain: {kind: flat, contact_solver: 1}\n", ("a string",)),
                                        ("terrain: {kind: flat, contact_solver: null}\n", ("a string",))])
def test_bad_contact_solver_exits_2_naming_the_field(capsys, tmp_path, text, words):
    from test_bad_input import _run

    _run(capsys, tmp_path, text, "terrain.contact_solver", *words)


@pytest.mark.slow
def test_nsgs_runs_are_reproducible_and_resume_byte_for_byte():
    """A random terrain (seeded) with the default contact (NSGS and the friction pair): the same scenario gives the
    same bytes, on both backends, and a run resumed from its checkpoint continues byte for byte."""
    from test_cli import ROOT

    from quadturn import scenario
    from quadturn.master import Execution
    from quadturn.master.checkpoint import Checkpoint

    sc = scenario.load(ROOT / "scenarios" / "flat_turn.yaml",
                       ["duration=3", "seed=7",
                        "terrain={kind: random, max_height: 0.01}"])
    got = []
    full = Execution(sc, native=True, checkpoint_at=[1.5]).run(on_checkpoint=got.append)
    assert full.status == "completed"
    table = full.recorder.table().tobytes()
    assert Execution(sc, native=False).run().recorder.table().tobytes() == table
    ck = Checkpoint.from_bytes(got[0].to_bytes(), "m.ckpt")
    assert TerrainSpec.from_dict(ck.scenario().terrain).contact_solver == "nsgs"
    for resumed in (True, False):
        assert Execution(ck.scenario(), native=resumed, resume=ck).run().recorder.table().tobytes() == table


# Contact stiffness (issue 26): the paper's ground is 2000 kN/m and 1 kN s/m. DART scales the LCP diagonal by
# (1 + cfm) (a compliance relative to each contact's inverse effective mass), and its error reduction removes
# ERP of the depth per step whatever the load: no constant spring or damper.
def _standing(cfm: float, drop: float = 0.0) -> tuple[float, float, float]:
    """The robot on its PD legs (300/6) standing 1.5 s, or dropped from ``drop`` m: (mean penetration of the feet
    at the end, mean f_n at the end, the largest penetration on the way), m and N."""
    from quadturn.plant.contact import ContactParameters

    p = Plant(contact=ContactParameters.from_spring_damper(cfm=cfm), native=False)
    q0, r = p.read("q").copy(), p.robot.foot_radius
    if drop:
        q = p.skeleton.getPositions()
        q[5] += drop
        p.skeleton.setPositions(q)
    deepest = 0.0
    for _ in range(1500):
        p.set_tau(300.0 * (q0 - p.read("q")) - 6.0 * p.read("dq"))
        p.step()
        deepest = max(deepest, float((r - p.read("foot_pos")[2::3]).max()))
    return float((r - p.read("foot_pos")[2::3]).mean()), float(p.read("f_n").mean()), deepest


def test_the_default_contact_is_rigid_and_cfm_gives_a_pose_dependent_stiffness():
    """The default (ERP 0.9995, cfm 1e-5) holds the standing robot with its feet < 0.1 um deep (the paper's spring:
    m g / 4 / k = 29 um) and a 5 cm drop sinks them about 1 mm for a step. A relative cfm of 0.1 gives the
    standing robot 2.28 MN/m per foot (2.28e5 / cfm N/m, this pose only: docs/background/fidelity.md, Plant
    fidelity)."""
    pen, fn, _ = _standing(1e-5)
    assert pen < 1e-7 and fn == pytest.approx(24.0 * 9.81 / 4, rel=0.05)
    _, _, deepest = _standing(1e-5, drop=0.05)
    assert 0.5e-3 < deepest < 2e-3
    pen, fn, _ = _standing(0.1)
    assert fn / pen == pytest.approx(2.28e6, rel=0.05)


def _nsgs_standing(joint_friction: float, steps: int = 300):
    """The default robot (its welded bodies merged: ``collision="primitives"``, the same shapes) standing on the
    default contact (NSGS) on a numpy PD, its 12 joints given a Coulomb friction (N·m; 0: as shipped), after 0.3 s
    of settling: DART's NSGS statistics over ``steps`` steps, the plant."""
    p = Plant(terrain=DEFAULT, native=False, collision="primitives")
    for i in p._idx:
        p.skeleton.getDof(int(i)).setCoulombFriction(joint_friction)
    q0 = p.read("q").copy()

    def stand(n: int) -> None:
        for _ in range(n):
            p.set_tau(300.0 * (q0 - p.read("q")) - 5.0 * p.read("dq"))
            p.step()

    stand(300)
    nsgs = p.world.getConstraintSolver().getBoxedLcpSolver()
    nsgs.resetStats()
    stand(steps)
    return nsgs.getStats(), p


def test_joint_friction_rows_make_nsgs_stop_at_its_cap():
    """Issue 27's go1 (0.2 N·m on each joint; docs/tutorials/own-robot.md, Under NSGS the friction costs far more):
    as shipped (no joint friction) NSGS converges to its tolerance in 2-3 sweeps every step; with go1's friction on the
    same robot it stops at DART's cap of 100 sweeps unconverged in part of the steps (never failing over to
    Dantzig). The reason, computed here with numpy: the 12 joint-friction rows added to the 12 rows of the four
    foot contacts make a Delassus matrix J M^-1 J^T of 24 rows and rank 18 (the floating base's 6 + 12 joints), on
    which Gauss-Seidel converges slowly."""
    shipped, p = _nsgs_standing(0.0)
    assert shipped.numSolves == 300 and shipped.numConverged == 300 and shipped.numIterations <= 3 * 300
    assert not any(p.skeleton.getDof(i).getCoulombFriction() for i in range(p.skeleton.getNumDofs()))
    rubbed, p = _nsgs_standing(0.2)
    assert rubbed.numSolves == 300 and rubbed.numFailed == 0
    assert rubbed.numAcceptedAtCap > 30 and rubbed.numIterations > 10 * 3 * 300
    assert rubbed.maxViolation > 10 * p.world.getConstraintSolver().getBoxedLcpSolver().getOptions().tolerance
    sk = p.skeleton
    feet = [sk.getBodyNode(i) for i in range(sk.getNumBodyNodes()) if sk.getBodyNode(i).getNumChildBodyNodes() == 0]
    assert len(feet) == 4 and p.read("contact").all()
    joints = np.zeros((12, sk.getNumDofs()))
    joints[np.arange(12), p._idx] = 1.0
    jac = np.vstack([sk.getLinearJacobian(b) for b in feet] + [joints])
    delassus = jac @ np.linalg.inv(sk.getMassMatrix()) @ jac.T
    assert delassus.shape == (24, 24) and np.linalg.matrix_rank(delassus) == 18 == sk.getNumDofs()
    assert np.linalg.matrix_rank(delassus[:12, :12]) == 12


def test_the_native_step_sets_each_feet_coefficient_in_the_aspects_dartpy_reads():
    """native.c gives a foot's shapes the coefficient of its next step through their DynamicsAspects (as
    Plant._apply_friction does): before every native step of a robot dropped and then pushed sliding, each foot
    shape's coefficient as dartpy reads it is the one the previous step chose (``foot_friction``), through switches
    both ways, and the native and Python plants step to the same outputs."""
    from quadturn.plant import plant as plant_module

    if plant_module.native_nsgs_self_test():
        pytest.skip("no native plant here")
    nat, ref = Plant(terrain=DEFAULT, native=True), Plant(terrain=DEFAULT, native=False)
    assert nat.native and not ref.native
    holds = [_held(p, locked=False) for p in (nat, ref)]
    seen = set()
    for k in range(900):
        if k == 300:
            for p in (nat, ref):
                p.push([0.9 * p.mass * 9.81, 0.0, 0.0], 0.3)
        chosen = nat.foot_friction.copy()
        for hold, p in zip(holds, (nat, ref), strict=True):
            hold()
            p.step()
        held = [[a.getFrictionCoeff() for a in aspects] for aspects in nat._foot_dynamics]
        for b, values in enumerate(held):
            assert values and values == [chosen[b]] * len(values)
            seen.add(chosen[b])
        np.testing.assert_array_equal(nat.outputs, ref.outputs)
    assert seen == {MU_S, MU}
