"""The FMU wrapper refuses what it cannot represent or did not make, through the FMI calls: each refusal returns
fmi2Error with a log line and leaves the instance byte-identical (its serialized state), and the instance then
runs exactly like an untouched twin. Fuzzing runs in a subprocess so that a hang or a crash fails the test."""

import json
import math
import struct
import subprocess
import sys
from collections import Counter
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2FMUstate
from fmu_models import TOY_DT, TOY_TABLE, Slave, built_toy_fmu, python_reference, start_params, toy_inputs

from quadturn.varspec import Variable, VariableTable

ERROR = 3
NAN, INF = math.nan, math.inf
TIME_TOL = 1e-6 * TOY_DT  # STEP_SLACK * MODEL_DT
PHASE = {"instantiated": 1, "init": 2, "step": 4, "step_failed": 8, "terminated": 16, "error": 32}

# The serialized layout (version 2): header, SimState, FNV-1a 64 of both.
HEADER = struct.Struct("<III64s")
SCALARS = struct.Struct("<iiddq")
SCALAR_NAMES = ("phase", "dirty", "t_start", "time", "n_steps")
NX, NU, NP, NY = (TOY_TABLE.n_state, TOY_TABLE.size("input"), TOY_TABLE.size("parameter"),
                  TOY_TABLE.size("output"))
ARRAYS = (("x", NX), ("x_prev", NX), ("u", NU), ("p", NP), ("y", NY))
BODY_START = HEADER.size
BODY_END = HEADER.size + SCALARS.size + 8 * sum(n for _, n in ARRAYS)


def fnv1a64(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def reseal(blob: bytes) -> bytes:
    """blob with its checksum recomputed (so that only the state validation can refuse it)."""
    return blob[:-8] + struct.pack("<Q", fnv1a64(blob[:-8]))


def decode(blob: bytes) -> dict:
    fields = dict(zip(SCALAR_NAMES, SCALARS.unpack_from(blob, BODY_START), strict=True))
    at = BODY_START + SCALARS.size
    for name, n in ARRAYS:
        fields[name] = np.frombuffer(blob, "<f8", n, at).copy()
        at += 8 * n
    return fields


def encode(blob: bytes, fields: dict) -> bytes:
    """blob with its body replaced by fields, resealed."""
    body = SCALARS.pack(*(fields[n] for n in SCALAR_NAMES))
    body += b"".join(np.asarray(fields[name], "<f8").tobytes() for name, _ in ARRAYS)
    return reseal(blob[:BODY_START] + body + blob[BODY_END:])


def pindex(name: str) -> int:
    return TOY_TABLE.offset(name)[1]


def state_bytes(s: Slave) -> bytes:
    """The instance's whole state as (deterministic) serialized bytes."""
    st = s.fmu.getFMUstate()
    try:
        return s.fmu.serializeFMUstate(st)
    finally:
        s.fmu.freeFMUstate(st)


def refused(s: Slave, fragment: str, fn, *args, **kwargs) -> None:
    """fn(*args, **kwargs) returns fmi2Error, logs a line containing fragment and leaves the state of s
    byte-identical."""
    before = state_bytes(s)
    n = len(s.log)
    with pytest.raises(FMICallException) as exc:
        fn(*args, **kwargs)
    assert exc.value.status == ERROR
    logged = [m for _, m in s.log[n:]]
    assert any(fragment in m for m in logged), logged
    assert state_bytes(s) == before


def lockstep(slaves, k0: int, n: int, t0: float = 0.0) -> np.ndarray:
    """n steps of dt from step k0 with the same inputs on every slave; their outputs and states must agree."""
    ys = []
    for k in range(k0, k0 + n):
        outs = []
        for s in slaves:
            s.set_inputs(toy_inputs(np.array([k * TOY_DT]))[0])
            s.fmu.doStep(t0 + k * TOY_DT, TOY_DT)
            outs.append(s.outputs())
        for y in outs[1:]:
            np.testing.assert_array_equal(y, outs[0])
        ys.append(outs[0])
    assert len({state_bytes(s) for s in slaves}) == 1
    return np.array(ys)


@pytest.fixture(scope="module")
def fmu():
    return built_toy_fmu()


@pytest.fixture
def pair(fmu):
    """Two identical instances, a and its twin, initialized and stepped 5 times."""
    a, twin = Slave(fmu, "a"), Slave(fmu, "twin")
    for s in (a, twin):
        s.init({"mode": 1})
    lockstep((a, twin), 0, 5)
    yield a, twin
    for s in (a, twin):
        s.fmu.freeInstance()


@pytest.mark.parametrize(("h", "fragment"), [
    (9.3e15, "t + h = 9300000000000000 cannot be represented"),
    (1e16, "cannot be represented"),
    (1e300, "cannot be represented"),
    (sys.float_info.max, "cannot be represented"),
    (INF, "invalid communication step size"),
    (NAN, "invalid communication step size"),
    (-INF, "invalid communication step size"),
    (-TOY_DT, "invalid communication step size"),
    (0.0, "invalid communication step size"),
    (1e-300, "does not advance the FMU time"),
    (1e-19, "does not advance the FMU time"),
])
def test_steps_that_cannot_be_represented_are_refused(pair, h, fragment):
    a, twin = pair
    refused(a, fragment, a.fmu.doStep, 5 * TOY_DT, h)
    lockstep((a, twin), 5, 20)


@pytest.mark.parametrize("t", [5 * TOY_DT + 2 * TIME_TOL, 5 * TOY_DT - 2 * TIME_TOL, 0.0, 1.0, -1e300])
def test_communication_point_off_the_fmu_time_is_refused(pair, t):
    a, twin = pair
    refused(a, "differs from the FMU time", a.fmu.doStep, t, TOY_DT)
    lockstep((a, twin), 5, 20)


@pytest.mark.parametrize("t", [NAN, INF, -INF])
def test_non_finite_communication_point_is_refused(pair, t):
    a, twin = pair
    refused(a, "invalid communication step size", a.fmu.doStep, t, TOY_DT)
    lockstep((a, twin), 5, 20)


def test_communication_point_within_the_tolerance_is_accepted(pair):
    a, twin = pair
    a.fmu.doStep(5 * TOY_DT + 0.5 * TIME_TOL, TOY_DT)
    twin.fmu.doStep(5 * TOY_DT, TOY_DT)
    np.testing.assert_array_equal(a.outputs(), twin.outputs())


@pytest.mark.parametrize(("kwargs", "fragment"), [
    ({"startTime": 1e300}, "startTime = 1.0000000000000001e+300 cannot be represented"),
    ({"startTime": 2.0**24}, "cannot be represented: doubles there are 3.72529e-09 apart"),
    ({"startTime": -(2.0**24)}, "cannot be represented"),
    ({"startTime": NAN}, "startTime = nan is not finite"),
    ({"startTime": INF}, "startTime = inf is not finite"),
    ({"stopTime": NAN}, "stopTime = nan is not finite"),
    ({"stopTime": INF}, "stopTime = inf is not finite"),
    ({"stopTime": 1e300}, "stopTime = 1.0000000000000001e+300 cannot be represented"),
    ({"startTime": -1e7, "stopTime": 1e7}, "stopTime - startTime = 20000000 cannot be represented"),
    ({"startTime": 1.0, "stopTime": 0.5}, "stopTime 0.5 is before startTime 1"),
    ({"tolerance": NAN}, "invalid tolerance nan"),
    ({"tolerance": INF}, "invalid tolerance inf"),
    ({"tolerance": 0.0}, "invalid tolerance 0"),
    ({"tolerance": -1e-6}, "invalid tolerance"),
])
def test_experiment_values_that_cannot_be_used_are_refused(fmu, kwargs, fragment):
    a, twin = Slave(fmu, "a"), Slave(fmu, "twin")
    try:
        refused(a, fragment, a.fmu.setupExperiment, **kwargs)
        assert state_bytes(a) == state_bytes(twin)
        for s in (a, twin):
            s.init()
        lockstep((a, twin), 0, 20)
    finally:
        a.fmu.freeInstance()
        twin.fmu.freeInstance()


def test_times_just_below_the_limit_count_substeps_exactly(pair):
    """Below 2^24 s (for dt = 0.01) a master stepping t0 + k*dt gets every substep; the step reaching 2^24 is
    refused."""
    a, twin = pair
    t0 = 2.0**24 - 3.0
    n = 299  # t0 + 300*dt = 2^24
    for s in (a, twin):
        s.fmu.reset()
        s.init({"mode": 1}, t0=t0)
    ys = lockstep((a, twin), 0, n, t0)
    assert a.get("count") == n - 1
    p = start_params()
    p[pindex("mode")] = 1
    np.testing.assert_allclose(ys, python_reference(toy_inputs(np.arange(n) * TOY_DT), p), rtol=0, atol=1e-12)
    refused(a, "usable times are below 16777216 in magnitude", a.fmu.doStep, t0 + n * TOY_DT, TOY_DT)
    assert state_bytes(a) == state_bytes(twin)


@pytest.fixture
def blob(pair):
    """The serialized state of a after 5 steps (phase StepComplete, 5 substeps)."""
    return state_bytes(pair[0])


def _with(**changes):
    def change(fields):
        for key, value in changes.items():
            name, _, index = key.partition("__")
            if index:
                fields[name][int(index)] = value
            else:
                fields[name] = value
    return change


BAD_VALUE = "an input or parameter with a value fmi2Set* would refuse"
BAD_BODIES = [
    (_with(phase=0), "unknown phase"),
    (_with(phase=3), "unknown phase"),
    (_with(phase=64), "unknown phase"),
    (_with(phase=-1), "unknown phase"),
    (_with(dirty=2), "invalid output flag"),
    (_with(n_steps=-1), "substep count inconsistent with the time"),
    (_with(n_steps=-(2**63)), "substep count inconsistent with the time"),
    (_with(n_steps=6), "substep count inconsistent with the time"),
    (_with(n_steps=2**62), "substep count inconsistent with the time"),
    (_with(time=NAN), "start time or time not finite or not representable"),
    (_with(time=INF), "start time or time not finite or not representable"),
    (_with(time=1e300), "start time or time not finite or not representable"),
    (_with(t_start=NAN), "start time or time not finite or not representable"),
    (_with(t_start=-(2.0**24)), "start time or time not finite or not representable"),
    (_with(t_start=1.0), "time before the start time"),
    (_with(phase=PHASE["instantiated"]), "time or substep count set before initialization"),
    (_with(phase=PHASE["init"], n_steps=0), "time or substep count set before initialization"),
    (_with(phase=PHASE["error"], n_steps=4), "substep count inconsistent with the time"),
    (_with(phase=PHASE["error"], n_steps=2**62), "substep count inconsistent with the time"),
    (_with(x__0=NAN), "non-finite state or outputs"),
    (_with(x_prev__2=INF), "non-finite state or outputs"),
    (_with(y__6=-INF), "non-finite state or outputs"),
    (_with(u__0=11.0), BAD_VALUE),
    (_with(u__2=NAN), BAD_VALUE),
    (_with(p__0=0.0), BAD_VALUE),  # tau < min
    (_with(**{f"p__{pindex('mode')}": 1.5}), BAD_VALUE),  # not an Integer
    (_with(**{f"p__{pindex('mode')}": 3.0}), BAD_VALUE),  # > max
    (_with(**{f"p__{pindex('enable')}": 0.5}), BAD_VALUE),  # not a Boolean
]


@pytest.mark.parametrize(("change", "fragment"), BAD_BODIES)
def test_deserialize_refuses_an_invalid_state_with_a_valid_checksum(pair, blob, change, fragment):
    a, twin = pair
    fields = decode(blob)
    change(fields)
    refused(a, f"invalid state ({fragment})", a.fmu.deSerializeFMUstate, encode(blob, fields))
    lockstep((a, twin), 5, 20)


def _flip(at):
    return lambda b: b[:at] + bytes([b[at] ^ 0x01]) + b[at + 1:]


BAD_BUFFERS = [
    (_flip(BODY_START + 100), "checksum mismatch, the serialized state is corrupted"),
    (_flip(BODY_END), "checksum mismatch"),  # in the checksum itself
    (_flip(len(HEADER.pack(0, 0, 0, b"")) - 1), "checksum mismatch"),  # a padding byte after the GUID
    (_flip(0), "not a serialized state of this FMU"),  # magic
    (lambda b: reseal(b[:4] + struct.pack("<I", 1) + b[8:]), "not a serialized state"),  # version 1
    (lambda b: reseal(b[:8] + struct.pack("<I", 8) + b[12:]), "not a serialized state"),  # body size
    (_flip(20), "not a serialized state"),  # GUID
    (lambda b: b[:-1], "307 bytes, expected 308"),
    (lambda b: b + b"\0", "309 bytes, expected 308"),
    (lambda b: b"", "0 bytes, expected 308"),
    (lambda b: b * 2, "616 bytes, expected 308"),
]


@pytest.mark.parametrize(("corrupt", "fragment"), BAD_BUFFERS)
def test_deserialize_refuses_a_corrupted_or_foreign_buffer(pair, blob, corrupt, fragment):
    a, twin = pair
    assert len(blob) == BODY_END + 8 == 308
    refused(a, fragment, a.fmu.deSerializeFMUstate, corrupt(blob))
    lockstep((a, twin), 5, 20)


def test_serialized_bytes_are_deterministic_and_checksummed(pair, blob):
    a, twin = pair
    assert blob == state_bytes(twin)
    assert struct.unpack("<Q", blob[-8:])[0] == fnv1a64(blob[:-8])
    assert HEADER.unpack_from(blob)[:3] == (0x51544653, 2, BODY_END - BODY_START)
    assert decode(blob)["n_steps"] == 5 and decode(blob)["phase"] == PHASE["step"]


@pytest.mark.parametrize(("phase", "n_steps"), [("error", 9), ("terminated", 5)])
def test_a_valid_state_is_accepted_and_reset_recovers(pair, blob, phase, n_steps):
    """A state the FMU can reach (an Error after a failed substep, Terminated) is accepted; doStep is then an
    illegal call and fmi2Reset gives back a normal instance."""
    a, twin = pair
    fields = decode(blob)
    fields["phase"], fields["n_steps"] = PHASE[phase], n_steps
    a.fmu.setFMUstate(a.fmu.deSerializeFMUstate(encode(blob, fields)))
    name = {"error": "Error", "terminated": "Terminated"}[phase]
    refused(a, f"not allowed in state {name}", a.fmu.doStep, 5 * TOY_DT, TOY_DT)
    assert np.all(np.isfinite(a.outputs()))
    for s in (a, twin):
        s.fmu.reset()
        s.init()
    lockstep((a, twin), 0, 20)


def test_a_state_from_before_initialization_is_accepted(pair, fmu):
    a, twin = pair
    fresh = Slave(fmu, "fresh")
    try:
        early = state_bytes(fresh)
        assert decode(early)["phase"] == PHASE["instantiated"]
        a.fmu.setFMUstate(a.fmu.deSerializeFMUstate(early))
        refused(a, "not allowed in state Instantiated", a.fmu.doStep, 5 * TOY_DT, TOY_DT)
        for s in (a, twin):
            s.fmu.reset()
            s.init()
        lockstep((a, twin), 0, 20)
    finally:
        fresh.fmu.freeInstance()


@pytest.fixture(scope="module")
def other_fmu(tmp_path_factory):
    """A second FMU built from the same wrapper with other sizes: an integrator s += k*v*dt whose step gives NaN
    once s > 1.5."""
    from quadturn.fmu import build_fmu

    table = VariableTable((
        Variable("v", "input", "m/s", "Velocity", min=-1.0, max=1.0),
        Variable("k", "parameter", "1", "Gain", start=1.0),
        Variable("s", "output", "m", "Position"),
    ), n_state=1)
    x, u, p = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("p")
    init = ca.Function("other_init", [p], [ca.SX(0.0)])
    step = ca.Function("other_step", [x, u, p], [(x + 0.002 * p * u) * (1 + 1e-300 * ca.log(1.5 - x)), x])
    return build_fmu(init, step, table, "other_integrator", tmp_path_factory.mktemp("other"), dt=0.002)


def test_states_of_other_instances_and_other_fmus_are_refused(pair, other_fmu):
    import ctypes

    a, twin = pair
    other = Slave(other_fmu, "other")
    try:
        other.init()
        other.fmu.doStep(0.0, 0.002)
        for owner in (twin, other):
            st = owner.fmu.getFMUstate()
            refused(a, "not a state of this instance", a.fmu.setFMUstate, st)
            refused(a, "not a state of this instance", a.fmu.serializeFMUstate, st)
            refused(a, "not a state of this instance", a.fmu.freeFMUstate, st)
            refused(a, "not a state of this instance", a.fmu.fmi2GetFMUstate, a.fmu.component, ctypes.byref(st))
            refused(a, "not a state of this instance", a.fmu.deSerializeFMUstate, state_bytes(a), st)
            owner.fmu.freeFMUstate(st)  # still the owner's, and intact
            assert not st
        refused(a, "156 bytes, expected 308", a.fmu.deSerializeFMUstate, state_bytes(other))
        refused(a, "not a serialized state", a.fmu.deSerializeFMUstate, state_bytes(other).ljust(308, b"\0"))
        refused(a, "is NULL", a.fmu.setFMUstate, fmi2FMUstate())
        refused(a, "is NULL", a.fmu.fmi2SerializedFMUstateSize, a.fmu.component, fmi2FMUstate(),
                ctypes.byref(ctypes.c_size_t()))
    finally:
        other.fmu.freeInstance()
    lockstep((a, twin), 5, 20)


def test_a_failed_substep_keeps_the_last_good_outputs_and_a_state_that_round_trips(other_fmu):
    s = Slave(other_fmu, "failing")
    try:
        s.init({"k": 100.0})
        s.set("v", 1.0)  # 0.2 per substep: the substep from s = 1.6 fails
        n = len(s.log)
        with pytest.raises(FMICallException) as exc:
            s.fmu.doStep(0.0, 20 * 0.002)
        assert exc.value.status == ERROR
        assert [m for _, m in s.log[n:]] == [
            "fmi2DoStep: the step function failed or gave non-finite values at substep 8."]
        assert s.get("s") == pytest.approx(1.4, abs=1e-12)  # y of the last good substep
        blob = state_bytes(s)
        phase, _, _, time, n_steps = SCALARS.unpack_from(blob, BODY_START)
        assert (phase, time, n_steps) == (PHASE["error"], 0.0, 8)  # more substeps than the time accounts for
        s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(blob))
        assert state_bytes(s) == blob
        refused(s, "not allowed in state Error", s.fmu.doStep, 0.0, 0.002)
        s.fmu.reset()
        s.init()
        s.fmu.doStep(0.0, 0.002)
    finally:
        s.fmu.freeInstance()


def test_deserialize_reuses_a_state_of_this_instance(pair, blob):
    a, twin = pair
    st = a.fmu.getFMUstate()
    lockstep((a, twin), 5, 3)
    again = a.fmu.deSerializeFMUstate(blob, st)
    assert again.value == st.value
    a.fmu.setFMUstate(st)
    a.fmu.freeFMUstate(st)
    assert state_bytes(a) == blob


@pytest.mark.parametrize("seed", [NAN, INF, -INF])
def test_directional_derivative_refuses_non_finite_seeds(pair, seed):
    a, twin = pair
    y, r = a.vrs(["y[1]", "e[1]"]), a.vrs(["r[1]", "d"])
    refused(a, "is not finite", a.fmu.getDirectionalDerivative, y, r, [1.0, seed])
    lockstep((a, twin), 5, 20)


# ---------------------------------------------------------------- fuzzing, in a subprocess (hangs and crashes fail)

def _in_subprocess(function: str, *args, timeout: float = 300) -> dict:
    """Run this module's function(*args) in a fresh Python; it prints a JSON summary as its last line."""
    here = Path(__file__).resolve()
    code = (f"import sys; sys.path.insert(0, {str(here.parent)!r}); import {here.stem} as m; "
            f"m.{function}(*sys.argv[1:])")
    res = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True,
                         timeout=timeout)
    assert res.returncode == 0, (res.returncode, res.stderr[-3000:])
    return json.loads(res.stdout.splitlines()[-1])


def _corruptions(blob: bytes, rng: np.random.Generator, n: int):
    """n corrupted copies of blob: byte flips anywhere, truncations, extensions, random slices, random bytes."""
    for i in range(n):
        kind = i % 5
        b = bytearray(blob)
        if kind == 0:
            at = rng.choice(len(b), size=rng.integers(1, 9), replace=False)
            for j in at:
                b[j] ^= int(rng.integers(1, 256))
        elif kind == 1:
            b = b[:rng.integers(0, len(b))]
        elif kind == 2:
            b += rng.bytes(int(rng.integers(1, 17)))
        elif kind == 3:
            lo = int(rng.integers(0, len(b) - 8))
            b[lo:lo + 8] = rng.bytes(8)
        else:
            b = bytearray(rng.bytes(len(b)))
        if bytes(b) != blob:
            yield bytes(b)


def _fuzz_body(blob: bytes, rng: np.random.Generator, n: int):
    """n copies of blob with the body changed and the checksum recomputed: random bit flips, or a field set to a
    random special value."""
    specials = [0.0, -0.0, 1.0, -1.0, 0.5, 3.0, 11.0, 1e-300, 1e300, sys.float_info.max, INF, -INF, NAN]
    for i in range(n):
        b = bytearray(blob)
        if i % 2:
            for _ in range(rng.integers(1, 4)):
                at = int(rng.integers(BODY_START, BODY_END))
                b[at] ^= 1 << int(rng.integers(0, 8))
        else:
            fields = decode(blob)
            name = rng.choice([*SCALAR_NAMES, *(a for a, _ in ARRAYS)])
            if name in ("phase", "dirty"):
                fields[name] = int(rng.choice([0, 1, 2, 4, 8, 16, 32, 64, -1, 2**31 - 1]))
            elif name == "n_steps":
                fields[name] = int(rng.choice([0, 4, 5, 6, 2**40, -1, -(2**63), 2**63 - 1]))
            elif name in ("t_start", "time"):
                fields[name] = float(rng.choice(specials + [0.05, 2.0**23, 2.0**24]))
            else:
                fields[name][rng.integers(0, len(fields[name]))] = rng.choice(specials)
            b = bytearray(encode(blob, fields))
        if bytes(b) != blob:
            yield reseal(bytes(b))


def _fuzz_main(fmu_path: str, seed: str, n: str, with_checksum: str) -> None:
    """Deserialize corrupted buffers into an instance: each is refused (fmi2Error, a log line, state unchanged)
    or, only if valid, accepted and then used: outputs, a doStep, fmi2Reset; never NaN with fmi2OK."""
    rng = np.random.default_rng(int(seed))
    a, twin = Slave(Path(fmu_path), "a"), Slave(Path(fmu_path), "twin")
    for s in (a, twin):
        s.init({"mode": 1})
    lockstep((a, twin), 0, 5)
    blob = state_bytes(a)
    reference = Slave(Path(fmu_path), "reference")
    reference.init()
    lockstep((reference,), 0, 5)
    fresh_run = state_bytes(reference)
    corruptions = _fuzz_body if with_checksum == "1" else _corruptions
    outcomes: Counter = Counter()
    for bad in corruptions(blob, rng, int(n)):
        k = len(a.log)
        try:
            st = a.fmu.deSerializeFMUstate(bad)
        except FMICallException as exc:
            assert exc.status == ERROR and len(a.log) > k
            outcomes[a.log[-1][1].split(": ", 1)[1]] += 1
            assert state_bytes(a) == blob
            continue
        outcomes["accepted"] += 1
        _use_accepted_state(a, st, decode(bad)["time"])
        a.fmu.reset()
        a.init()
        lockstep((a,), 0, 5)
        assert state_bytes(a) == fresh_run
        a.fmu.setFMUstate(a.fmu.deSerializeFMUstate(blob))
    lockstep((a, twin), 5, 20)
    print(json.dumps(dict(outcomes)))


def _ok_or_error(s: Slave, fn, *args):
    """fn(*args) either succeeds or fails with fmi2Error and a log line."""
    k = len(s.log)
    try:
        return fn(*args)
    except FMICallException as exc:
        assert exc.status == ERROR and len(s.log) > k
        return None


def _use_accepted_state(s: Slave, st, t: float) -> None:
    s.fmu.setFMUstate(st)
    s.fmu.freeFMUstate(st)
    for _ in range(2):
        y = _ok_or_error(s, s.outputs)
        assert y is None or np.all(np.isfinite(y))
        _ok_or_error(s, s.fmu.doStep, t, TOY_DT)
        t += TOY_DT


@pytest.mark.parametrize("with_checksum", [False, True])
def test_random_corruption_of_serialized_states(fmu, with_checksum):
    """Without a valid checksum every corruption is refused (FNV-1a catches every single-byte change); with the
    checksum recomputed, the state validation refuses what the FMU cannot reach and what it accepts runs."""
    outcomes = _in_subprocess("_fuzz_main", fmu, 20260512, 3000, int(with_checksum))
    accepted = outcomes.pop("accepted", 0)
    assert accepted + sum(outcomes.values()) > 2900
    if with_checksum:
        assert accepted > 500 and sum(outcomes.values()) > 1000, outcomes
        assert all(m.startswith("invalid state") for m in outcomes) and len(outcomes) >= 7, outcomes
    else:
        assert accepted == 0, outcomes
        sizes = {f"{n} bytes, expected 308." for n in range(1000)}
        header = "not a serialized state of this FMU (magic, version, size or GUID)."
        assert set(outcomes) - sizes == {"checksum mismatch, the serialized state is corrupted.", header}, outcomes


def _cycles_main(fmu_path: str, n: str) -> None:
    """n instantiate/free cycles on one loaded library, each with states, a refused corrupted state and bad
    calls; then the memory callbacks must balance."""
    s = Slave(Path(fmu_path), "cycle")
    f = s.fmu
    blob = None
    for _ in range(int(n)):
        f.fmi2FreeInstance(f.component)
        f.instantiate(callbacks=s._cb)
        s.init()
        f.doStep(0.0, 2.5 * TOY_DT)
        blob = state_bytes(s)
        st = f.deSerializeFMUstate(blob)
        f.setFMUstate(st)
        f.freeFMUstate(st)
        for bad in (blob[:-1], blob[:-8] + bytes(8)):
            _ok_or_error(s, f.deSerializeFMUstate, bad)
        _ok_or_error(s, f.doStep, 0.0, 1e300)
        f.terminate()
    f.freeInstance()
    print(json.dumps({"n_steps": decode(blob)["n_steps"], "errors": sum(st == ERROR for st, _ in s.log)}))


def test_1000_instantiate_free_cycles_with_states_and_refusals(fmu):
    res = _in_subprocess("_cycles_main", fmu, 1000)
    assert res == {"n_steps": 2, "errors": 3000}


def test_every_state_the_fmu_reaches_is_accepted_back(fmu):
    """Random legal call sequences (non-multiple steps, start times up to the limit, set values, terminate,
    reset): every state they reach serializes and deserializes (also into another instance) to the same bytes."""
    rng = np.random.default_rng(7)
    a, other = Slave(fmu, "a"), Slave(fmu, "other")
    try:
        t = 0.0
        for i in range(600):
            op = rng.integers(0, 10) if i else 9
            if op < 5:
                h = float(rng.choice([0.3, 1.0, 2.5, 7.0, 1e-3]) * TOY_DT)
                a.fmu.doStep(t, h)
                t += h
            elif op < 7:
                a.set_inputs(rng.uniform(-5, 5, NU))
                a.set(str(rng.choice(["gain[1]", "limit"])), float(rng.uniform(0, 3)))
            elif op == 7:
                a.outputs()
            elif op == 8:
                a.fmu.terminate()
                a.fmu.reset()
                op = 9
            if op == 9:
                t = float(rng.choice([0.0, -3.7, 123.456, 2.0**23 + 0.3, -(2.0**24) + 50.0]))
                a.fmu.reset()
                a.init({"mode": int(rng.integers(0, 3)), "x_init[2]": float(rng.uniform(-2, 2))}, t0=t)
            blob = state_bytes(a)
            st = other.fmu.deSerializeFMUstate(blob)
            other.fmu.setFMUstate(st)
            other.fmu.freeFMUstate(st)
            assert state_bytes(other) == blob
            assert not [m for _, m in a.log + other.log], a.log + other.log
    finally:
        a.fmu.freeInstance()
        other.fmu.freeInstance()
