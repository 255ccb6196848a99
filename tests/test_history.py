"""Determinism across a process's history (issue 26): a run's bytes must not depend on what ran before it in the
same process, as in ``compare`` (one process, one scenario after the other) and in a sweep's worker."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from test_cli import QUADTURN, ROOT
from test_cli import _run as quadturn

from quadturn.plant import Plant
from quadturn.plant.terrain import TerrainSpec

SHORT = ("--set", "duration=4", "--no-report", "--quiet")
DANTZIG = ("--set", "terrain.contact_solver=dantzig", "--set", "terrain.friction_static=null")
"""The contact of the tables before issue 26: Dantzig, one coefficient."""


@pytest.mark.slow
def test_a_run_after_other_scenarios_in_the_same_process_gives_the_bytes_of_the_run_alone(tmp_path):
    """With Dantzig (``contact_solver: dantzig``, one coefficient), paper_variable_impedance run alone and the same
    run after straight_trot and flat_turn in one ``compare`` process give byte-identical tables (the default, NSGS:
    below)."""
    alone = quadturn("run", "paper_variable_impedance", *SHORT, *DANTZIG, "--out", str(tmp_path / "alone"))
    after = quadturn("compare", "straight_trot", "flat_turn", "paper_variable_impedance", *SHORT, *DANTZIG,
                     "--out", str(tmp_path / "after"))
    assert alone.returncode == 0 and after.returncode == 0, alone.stderr + after.stderr
    first = (tmp_path / "alone" / "timeseries.csv").read_bytes()
    assert len(first) > 10_000
    assert (tmp_path / "after" / "paper_variable_impedance" / "timeseries.csv").read_bytes() == first



def _quadturn(*args):
    return subprocess.run([QUADTURN, *args], capture_output=True, text=True, cwd=ROOT, timeout=1200)


@pytest.mark.slow
def test_with_nsgs_a_run_after_two_60_s_scenarios_in_the_same_process_gives_the_bytes_of_the_run_alone(tmp_path):
    """The NSGS case (issue 26): paper_variable_impedance with the default contact, NSGS and the paper's 0.9 / 0.6,
    its full 60 s, run alone and after straight_trot and flat_turn (60 s each) in one ``compare`` process. Before
    every terrain collision object was renewed each step (plant.Plant._cold_start) these ended apart, e.g. stuck
    at +8.09 % alone and completed at +47.6 % after the two (first difference at t = 21.56 s); how far apart
    depended on the process's heap, so the restore test below is the one that fails every time without the fix."""
    quiet = ("--no-report", "--quiet")
    alone = _quadturn("run", "paper_variable_impedance", *quiet, "--out", str(tmp_path / "alone"))
    after = _quadturn("compare", "straight_trot", "flat_turn", "paper_variable_impedance", *quiet,
                      "--out", str(tmp_path / "after"))
    assert alone.returncode == 0 and after.returncode == 0, alone.stderr + after.stderr
    first = (tmp_path / "alone" / "timeseries.csv").read_bytes()
    assert first.count(b"\n") == 6001  # the header and 60 s at 10 ms
    assert (tmp_path / "after" / "paper_variable_impedance" / "timeseries.csv").read_bytes() == first


def _hold(p, q0, k0, k1, rec):
    """PD hold on q0 with a small sinusoid on every joint, steps k0..k1-1, each step's outputs into rec."""
    for k in range(k0, k1):
        p.set_tau(80.0 * (q0 - p.read("q")) - 2.0 * p.read("dq") + 3.0 * np.sin(0.02 * k + np.arange(12.0)))
        p.step()
        rec.append(p.outputs.copy())


@pytest.mark.parametrize("native", [True, False])
def test_with_nsgs_a_state_restored_beside_a_box_continues_bit_for_bit(native):
    """The mechanism behind the NSGS history dependence: DART seeds NSGS with the last step's impulses from the DART
    detector's persistent contact manifolds, kept per pair of collision objects outside the plant's state. The
    cold start renewed only the ground's object, so a foot on a box started its solve from the last step's
    impulse: a plant with another history, restored to the same state, differed from the first step on (measured:
    the step after the restore, both backends). The robot stands on the paper terrain with its RF foot on the first
    box (bump_0) and three on the ground."""
    terrain = TerrainSpec.paper(radius=1.5, direction=1)  # the default contact: NSGS, 0.9 / 0.6
    z = Plant(native=native).read("pos")[2] + 0.02

    def make():
        return Plant(terrain, base_xyz=(1.0, 0.44, z), native=native)

    a = make()
    assert a.native == native
    # The side renewed each step: the robot's five shapes (a tie with the paper terrain's five goes to the robot).
    assert [f.getBodyNodePtr().getSkeleton().getName() for f in a._lcp_frames] == [a.skeleton.getName()] * 5
    q0 = a.default_q0()
    _hold(a, q0, 0, 300, [])
    pairs = sorted((c.collisionObject1.getShapeFrame().getName(), c.collisionObject2.getShapeFrame().getName())
                   for c in a.world.getLastCollisionResult().getContacts())
    assert [p[0] for p in pairs] == ["bump_0", "ground", "ground", "ground"], pairs
    state, ref = a.save_state(), []
    _hold(a, q0, 300, 600, ref)
    fresh, again = make(), []
    fresh.restore_state(state)
    _hold(fresh, q0, 300, 600, again)
    a.restore_state(state)
    same = []
    _hold(a, q0, 300, 600, same)
    for got in (again, same):
        assert np.array_equal(np.array(got), np.array(ref))
    assert abs(ref[-1][2] - z) < 0.05  # it stood


def _engine_off(p) -> None:
    """The renewal of the other detectors (the frames out of the group and back in: new collision objects)."""
    p._renewal = None
    p._st.lcp_fast = 0


@pytest.mark.parametrize("native", [True, False])
@pytest.mark.parametrize("where", ["flat", "box"])
def test_the_renewal_through_dart_s_engine_gives_the_bytes_of_new_collision_objects(native, where):
    """Plant._cold_start with DART's detector keeps the collision objects (native.py's Renewal: the engine's ids
    back last in, first out, the objects' manifolds forgotten, the solver's warm-start cache cleared): every
    step's outputs equal those of the renewal that takes the frames out of the group and puts them back, on flat
    ground (the ground's one frame renewed) and with a foot on a box (the robot's five, their ids reversed each
    step), through a save and a restore into the plant itself."""
    if where == "flat":
        terrain, xyz = TerrainSpec.flat(), None
    else:
        terrain = TerrainSpec.paper(radius=1.5, direction=1)
        xyz = (1.0, 0.44, Plant(native=native).read("pos")[2] + 0.02)
    fast, slow = (Plant(terrain, base_xyz=xyz, native=native) for _ in range(2))
    _engine_off(slow)
    assert fast.native == slow.native == native
    assert fast._renewal is not None and fast._st.lcp_fast == int(native)
    assert len(fast._lcp_frames) == (1 if where == "flat" else 5)
    q0 = fast.default_q0()
    runs = []
    for p in (fast, slow):
        rec: list = []
        _hold(p, q0, 0, 301, rec)  # an odd number of renewals: the ids reversed at the save
        state = p.save_state()
        _hold(p, q0, 301, 400, rec)
        p.restore_state(state)
        _hold(p, q0, 301, 400, rec)
        runs.append(np.array(rec))
    assert np.array_equal(runs[0], runs[1])
    assert np.array_equal(runs[0][301:400], runs[0][400:])
    if where == "box":
        contacts = fast.world.getLastCollisionResult().getContacts()
        names = {c.collisionObject1.getShapeFrame().getName() for c in contacts}
        assert "bump_0" in names, names
