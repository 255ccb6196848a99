"""The cropped collision set (issue 34): a large field steps like the same field with every box in the collision
group, bit for bit with DART's detector (both contact solvers, both backends, across grid cells and crop margins,
through a checkpoint), within the differences measured with the other detectors (``robot.crop: on``). The
closed-loop runs of 6 s take 20-60 s each on a loaded 2-core machine: marked slow."""

import functools
import gc
import math
import weakref
from pathlib import Path

import numpy as np
import pytest

import quadturn.plant
from quadturn import scenario
from quadturn.cli import main
from quadturn.master import Execution
from quadturn.master.checkpoint import Checkpoint
from quadturn.plant import Plant, TerrainSpec
from quadturn.plant.plant import reach
from quadturn.plant.terrain import BoxGrid, Terrain

SCENARIO = str(Path(__file__).resolve().parents[1] / "scenarios" / "flat_turn.yaml")
FIELD = 12.0
"""Side (m) of the random field the runs cross: 576 boxes at 4 per m², the robot reaches a few dozen."""


def _scenario(solver: str, duration: float = 6.0, *more: str):
    sets = [f"duration={duration}", "terrain.kind=random", f"terrain.extent={FIELD / 2:g}",
            "terrain.max_height=0.02", "terrain.density=4", f"terrain.contact_solver={solver}",
            "fmus.ctrl.parameters.radius=0.9", *more]
    if solver == "nsgs":
        sets.append("terrain.friction_static=0.9")
    return scenario.load(SCENARIO, sets)


def _run(monkeypatch, solver: str, crop: bool = True, native: bool = True, **kw):
    """A run of ``flat_turn`` on the field, and its plant's crop history (boxes in the group, trunk x, y)."""
    seen = []
    monkeypatch.setattr(quadturn.plant, "Plant", functools.partial(Plant, crop=crop))
    ex = Execution(_scenario(solver), native=native, **kw)
    monkeypatch.undo()
    p = ex.plant
    assert p.native == native

    def probe(t):
        seen.append((tuple(p.collision_boxes), *p.read("pos")[:2].tolist()))

    return ex.run(progress=probe, progress_every=0.01), seen


def _brute(boxes, x0, y0, x1, y1):
    """The boxes whose footprint's corners' bounding box overlaps the square (from the corners, not the grid's
    half extents)."""
    out = []
    for i, ((cx, cy, _), (sx, sy, _), yaw) in enumerate(boxes):
        c, s = math.cos(yaw), math.sin(yaw)
        xs = [cx + c * u * sx / 2 - s * v * sy / 2 for u in (-1, 1) for v in (-1, 1)]
        ys = [cy + s * u * sx / 2 + c * v * sy / 2 for u in (-1, 1) for v in (-1, 1)]
        if min(xs) <= x1 + 1e-12 and max(xs) >= x0 - 1e-12 and min(ys) <= y1 + 1e-12 and max(ys) >= y0 - 1e-12:
            out.append(i)
    return out


def test_the_grid_finds_the_boxes_that_overlap_a_square():
    boxes = TerrainSpec.random(seed=3, extent=8.0, density=2.0).boxes()
    grid = BoxGrid(boxes)
    assert grid.nx * grid.ny <= len(boxes) and grid.start[-1] == len(grid.items)
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(200):
        x, y = rng.uniform(-10, 10, 2)
        h = rng.uniform(0.05, 3.0)
        got = grid.query(x - h, y - h, x + h, y + h)
        assert got == _brute(boxes, x - h, y - h, x + h, y + h)
        hits += len(got)
    assert hits > 200
    assert grid.query(50, 50, 51, 51) == [] and BoxGrid([]).query(0, 0, 1, 1) == []


def test_reach_bounds_every_collision_shape_from_the_trunk():
    p = Plant(native=False)
    r = reach(p.skeleton)
    rng = np.random.default_rng(1)
    lo, hi = np.array(p.robot.joint_lower), np.array(p.robot.joint_upper)
    far = 0.0
    for _ in range(300):
        q = p.skeleton.getPositions()
        q[p._idx] = rng.uniform(lo, hi)
        q[:3] = rng.uniform(-1, 1, 3)
        p.skeleton.setPositions(q)
        for b in range(p.skeleton.getNumBodyNodes()):
            for sn in p.skeleton.getBodyNode(b).getShapeNodes():
                if sn.hasCollisionAspect():
                    box = sn.getShape().getBoundingBox()
                    T = sn.getWorldTransform()
                    for corner in (box.getMin(), box.getMax()):
                        far = max(far, float(np.linalg.norm(T.multiply(np.asarray(corner)) - q[3:6])))
    assert 0.5 < far <= r < 1.5 * far


@pytest.mark.parametrize("spec", [TerrainSpec.random(extent=10.0, seed=3), TerrainSpec.paper(),
                                  TerrainSpec.paper(direction=-1, bump_steps=3, first_angle=0.0)])
def test_the_boxes_arrays_are_what_dart_reads_back_from_the_built_shapes(spec):
    lazy, built = Terrain(spec, lazy=True), Terrain(spec)
    assert lazy.built == 0 and built.built == len(spec.boxes()) > 0
    assert lazy.boxes() == built.boxes() == [Terrain.read(sn) for sn in built.bump_nodes]
    x, y = lazy.boxes()[0][0][:2]
    assert lazy.height_at(x, y) == built.height_at(x, y) > 0


@pytest.mark.parametrize("native", [True, False])
def test_a_box_gets_its_dart_shape_when_it_first_enters_the_collision_group(native):
    """On a 100 m field (10 000 boxes) the plant builds the few dozen boxes near the robot; moved 3 m, it builds the
    new set's too (in C through native.c's make_box); the group holds the ground, the chosen boxes, the robot."""
    p = Plant(TerrainSpec.random(extent=50.0, ground_size=104.0), native=native)
    assert p.native == native and p._st.crop_on
    group = p.world.getConstraintSolver().getCollisionGroup()
    first = set(p.collision_boxes)
    assert 0 < len(first) < 50 and {i for i, sn in enumerate(p.terrain.bump_nodes) if sn is not None} == first
    q = p.skeleton.getPositions()
    q[3] += 3.0
    p.skeleton.setPositions(q)
    p.step()
    p.step()
    second = set(p.collision_boxes)
    assert second and not second & first
    assert {i for i, sn in enumerate(p.terrain.bump_nodes) if sn is not None} == first | second
    assert group.getNumShapeFrames() == 1 + len(second) + len(p._crop_robot)
    assert all(group.hasShapeFrame(p.terrain.bump_nodes[i]) for i in second)
    assert not any(group.hasShapeFrame(p.terrain.bump_nodes[i]) for i in first)


@pytest.mark.parametrize("native", [True, False])
def test_a_cropped_plant_is_freed_once_nothing_holds_it(native):
    """Nothing keeps a cropped plant, its terrain or its DART world alive past the last reference (issue 30: with
    native.c's ``make_box`` closing over the plant, a cycle through ctypes and numpy views that the garbage
    collector cannot traverse kept every run's plant in a sweep's worker: 0.3-0.5 MB a run)."""
    p = Plant(TerrainSpec.random(extent=5.0, seed=1), native=native)
    assert p.native == native and p._st.crop_on
    p.step()
    refs = [weakref.ref(p), weakref.ref(p.terrain)]
    del p
    gc.collect()
    assert [r() for r in refs] == [None, None]


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["dantzig", "nsgs"])
def test_a_large_field_runs_as_with_every_box_in_the_group(monkeypatch, solver):
    """The robot walks its circle across grid cells and crop margins: the table equals the uncropped run's."""
    full, _ = _run(monkeypatch, solver, crop=False)
    cropped, seen = _run(monkeypatch, solver)
    assert cropped.status == full.status == "completed"
    assert cropped.recorder.table().tobytes() == full.recorder.table().tobytes()
    sets = {s for s, _, _ in seen}
    assert len(sets) >= 3 and max(len(s) for s in sets) < 100  # the set changed; a sixth of the 576 at most
    ex = Execution(_scenario(solver))
    grid = ex.plant.terrain.grid()
    cells = {(math.floor((x - grid.x0) / grid.cell), math.floor((y - grid.y0) / grid.cell)) for _, x, y in seen}
    assert len(cells) >= 2  # the trunk crossed a grid-cell boundary


def test_both_backends_crop_alike(monkeypatch):
    a, _ = _run(monkeypatch, "nsgs", native=True)
    b, _ = _run(monkeypatch, "nsgs", native=False)
    assert a.recorder.table().tobytes() == b.recorder.table().tobytes()


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["dantzig", "nsgs"])
def test_a_checkpoint_on_a_large_field_resumes_byte_for_byte(monkeypatch, solver):
    """At an odd step (NSGS's renewal has reversed the robot's ids: the state says so) into a fresh run."""
    got = []
    full = Execution(_scenario(solver), checkpoint_at=[1.501]).run(on_checkpoint=got.append)
    ck = Checkpoint.from_bytes(got[0].to_bytes(), "mem.ckpt")
    assert ck.meta["plant"]["crop_rev"] == (1 if solver == "nsgs" else 0)
    for native in (True, False):
        res = Execution(ck.scenario(), native=native, resume=ck).run()
        assert res.recorder.table().tobytes() == full.recorder.table().tobytes()


@pytest.mark.parametrize("native", [True, False])
def test_with_nsgs_a_state_restored_after_an_odd_step_continues_bit_for_bit(native):
    """NSGS's renewal reverses the renewed frames' ids each step (the paper terrain: the robot's five, not cropped);
    a fresh plant holds them in the other order after an odd number of steps, and met the pairs in another order
    from the first step after the restore (measured before the id order was part of the state)."""
    terrain = TerrainSpec.from_dict({"kind": "paper", "contact_solver": "nsgs", "friction_static": 0.9})
    z = Plant(native=native).read("pos")[2] + 0.02

    def hold(p, k0, k1):
        out = []
        for k in range(k0, k1):
            p.set_input("tau", 300 * (q0 - p.read("q")) - 5 * p.read("dq") + 5 * np.sin(0.01 * k + np.arange(12)))
            p.step()
            out.append(p.outputs.copy())
        return np.array(out)

    a = Plant(terrain, base_xyz=(1.0, 0.44, z), native=native)
    assert not a._st.crop_on and len(a._lcp_frames) == 5
    q0 = a.default_q0()
    hold(a, 0, 301)
    state = a.save_state()
    assert state.crop_rev == 1
    ref = hold(a, 301, 601)
    fresh = Plant(terrain, base_xyz=(1.0, 0.44, z), native=native)
    fresh.restore_state(state)
    assert np.array_equal(hold(fresh, 301, 601), ref)


@pytest.mark.parametrize(("text", "crop"), [("", "auto"), ("crop: auto", "auto"), ("crop: on", "on"),
                                            ("crop: true", "on"), ("crop: off", "off"), ("crop: false", "off")])
def test_robot_crop_reads_words_and_yamls_booleans(tmp_path, text, crop):
    f = tmp_path / "s.yaml"
    f.write_text(f"duration: 1\nrobot: {{{text}}}\n")
    robot = scenario.load(str(f)).robot
    assert robot.crop == crop and robot.crop_flag == {"auto": None, "on": True, "off": False}[crop]


@pytest.mark.parametrize("value", ["maybe", "1", "[on]", "null", "'yes please'"])
def test_a_bad_robot_crop_is_one_line_exit_2_nothing_written(tmp_path, capsys, value):
    f = tmp_path / "s.yaml"
    f.write_text(f"duration: 1\nrobot:\n  crop: {value}\n")
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{f}: robot.crop: " in err and "'auto', 'on' or 'off'" in err
    assert "Traceback" not in err and not out.exists()


@pytest.mark.parametrize(("detector", "crop", "on"), [("dart", "auto", 1), ("dart", "off", 0), ("fcl", "auto", 0),
                                                      ("fcl", "on", 1), ("bullet", "on", 1), ("ode", "on", 1)])
def test_robot_crop_chooses_whether_the_plant_crops(detector, crop, on):
    """``auto`` crops with DART's detector only (what ran before the field); ``on`` with any; ``off`` with none."""
    p = Execution(_scenario("dantzig", 0.01, f"robot.detector={detector}", f"robot.crop={crop}")).plant
    assert p._st.crop_on == on
    assert (len(p.collision_boxes) < 100) == bool(on) and (p.terrain.built < 100) == bool(on)


def test_bullet_builds_a_100_m_field_when_cropped():
    """Uncropped, Bullet's plant on 10 000 boxes did not finish in 116 s of CPU (2.8 GB); cropped, only the boxes
    near the robot are built (bench_plant.py --fields: 0.2 s of CPU)."""
    p = Plant(TerrainSpec.random(extent=50.0, ground_size=104.0), detector="bullet", crop=True)
    assert p._st.crop_on and 0 < p.terrain.built < 50 and len(p.terrain.boxes()) == 10000


DETECTOR_BOUNDS = {
    ("fcl", "dantzig"): (1e-13, 1e-12, 1e-8),
    ("fcl", "nsgs"): (1e-4, 1e-2, 300.0),
    ("ode", "dantzig"): None,
    ("ode", "nsgs"): None,
    ("bullet", "dantzig"): None,
    ("bullet", "nsgs"): (1e-2, 0.1, 800.0),
}
"""Largest |cropped - uncropped| of the trunk position (m), a joint angle (rad) and a foot's normal force (N) over
3 s of flat_turn on the test's field, 3-4 times (rounding: 14-23 times) what was measured there:
fcl/dantzig 7.2e-15 m, 4.4e-14 rad, 7.0e-10 N; fcl/nsgs 3.0e-5 m, 2.3e-3 rad, 108 N; bullet/nsgs 2.9e-3 m,
2.4e-2 rad, 264 N. None: the same bytes (ODE both solvers; Bullet with Dantzig here, but in a 10 s run on the
envelope's field it differed after 9.15 s by 1e-6 N). Why: the same contacts come in another order. FCL's broad
phase is a dynamic AABB tree over what the group holds; Bullet's pair cache changes its order when NSGS's renewal
puts the robot's frames back among other boxes. Dantzig then sums in another order (rounding); NSGS's Gauss-Seidel
sweeps the contacts in that order and stops at its tolerance, so it ends elsewhere from the first reordered step,
and the closed loop grows that (docs/background/performance.md)."""


@pytest.mark.parametrize(("detector", "solver"), list(DETECTOR_BOUNDS))
def test_other_detectors_crop_within_the_measured_difference(detector, solver):
    runs = [Execution(_scenario(solver, 3.0, f"robot.detector={detector}", f"robot.crop={crop}",
                                'outputs.signals=["plant.*"]')).run() for crop in ("on", "off")]
    assert [r.status for r in runs] == ["completed"] * 2
    (a, b), bound = [r.recorder.table() for r in runs], DETECTOR_BOUNDS[detector, solver]
    if bound is None:
        assert a.tobytes() == b.tobytes()
        return
    names = [c.name for c in runs[0].recorder.columns]
    diff = np.abs(a - b)
    got = [diff[:, [i for i, n in enumerate(names) if n.startswith(pre)]].max() for pre in ("plant.pos",
                                                                                             "plant.q[", "plant.f_n")]
    assert 0 < got[0] <= bound[0] and got[1] <= bound[1] and got[2] <= bound[2], got


@pytest.mark.parametrize(("detector", "solver", "bound"), [("ode", "dantzig", 0), ("ode", "nsgs", 0),
                                                          ("bullet", "dantzig", 0), ("fcl", "dantzig", 1e-8)])
def test_a_checkpoint_with_another_detector_cropped_resumes(detector, solver, bound):
    """robot.crop: on; a checkpoint at an odd step resumes into fresh runs on both backends byte for byte (bound 0).
    Not with FCL: its dynamic AABB tree is not in the state, so a fresh plant's tree (built otherwise than the one
    the run grew) hands the contacts over in another order; measured the same without cropping (at most 4.9e-10
    with crop off, 4.5e-10 with crop on, Dantzig); NSGS grows it (2.3e-3)."""
    got = []
    sc = _scenario(solver, 3.0, f"robot.detector={detector}", "robot.crop=on")
    full = Execution(sc, checkpoint_at=[1.501]).run(on_checkpoint=got.append)
    ck = Checkpoint.from_bytes(got[0].to_bytes(), "mem.ckpt")
    assert ck.scenario().robot.crop == "on"
    for native in (True, False):
        res = Execution(ck.scenario(), native=native, resume=ck).run()
        a, b = res.recorder.table(), full.recorder.table()
        if bound == 0:
            assert a.tobytes() == b.tobytes()
        else:
            assert 0 < np.abs(a - b).max() <= bound
