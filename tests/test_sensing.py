"""Sensor models on connections and the actuator model: what each does, seeding, both backends, bad models."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from quadturn import scenario
from quadturn.cli import main
from quadturn.master import Execution
from quadturn.plant import Plant

ROOT = Path(__file__).resolve().parents[1]
FLAT = ROOT / "scenarios" / "flat_turn.yaml"
SIGNALS = "outputs.signals=[plant.rpy, plant.q, plant.tau, ctrl.rpy, ctrl.q, ctrl.dq]"


def _run(sensors: str = "", *sets: str, native: bool = True, seconds: float = 2.0):
    over = [f"duration={seconds}", "outputs.interval=0.001", "outputs.replay_rate=0", SIGNALS, *sets]
    if sensors:
        over.append(f"sensors=[{sensors}]")
    res = Execution(scenario.load(FLAT, over), native=native).run()
    table = res.recorder.table()
    return {c.name: table[:, i] for i, c in enumerate(res.recorder.columns)}, table, res


def _cols(cols: dict, prefix: str) -> np.ndarray:
    return np.column_stack([v for k, v in cols.items() if k.startswith(prefix + "[")])


def _seen(cols: dict, name: str, plant: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(what the controller took at steps 0 .. n-2, the plant signal it came from): a row at t_k holds the input
    the FMU got for the step that ended at t_k, from the plant at t_{k-1}."""
    get = (lambda n: _cols(cols, n)) if name not in cols else (lambda n: cols[n])
    return get(name)[1:], get(plant or name.replace("ctrl.", "plant."))[:-1]


@pytest.mark.parametrize("native", [True, False])
def test_delay_returns_the_value_from_d_steps_before(native):
    d = 7
    cols, _, res = _run(f"{{connection: ctrl.rpy, kind: delay, value: {d}}}", native=native)
    assert res.backend == ("native" if native else "python")
    seen, src = _seen(cols, "ctrl.rpy")
    np.testing.assert_array_equal(seen[d:], src[:-d])
    np.testing.assert_array_equal(seen[:d], np.repeat(src[:1], d, axis=0))
    np.testing.assert_array_equal(*_seen(cols, "ctrl.q"))  # other inputs exact


def test_noise_has_its_sigma_and_the_same_bytes_for_the_same_seed():
    sigma = 0.002
    model = f"{{connection: ctrl.rpy, kind: noise, value: {sigma}}}"
    cols, table, _ = _run(model, seconds=3.0)
    seen, src = _seen(cols, "ctrl.rpy")
    err = (seen - src).ravel()
    assert np.std(err) == pytest.approx(sigma, rel=0.05) and abs(np.mean(err)) < 0.05 * sigma
    _, again, _ = _run(model, seconds=3.0)
    assert again.tobytes() == table.tobytes()
    _, python, _ = _run(model, native=False, seconds=3.0)
    assert python.tobytes() == table.tobytes()
    _, other, _ = _run(model, "seed=1", seconds=3.0)
    assert other.tobytes() != table.tobytes()


def test_bias_random_walk_and_quantization():
    h, sigma_w, q = 0.001, 0.01, 0.004
    cols, table, _ = _run("{connection: 'ctrl.rpy[1]', kind: bias, value: 0.05}, "
                          f"{{connection: 'ctrl.rpy[2]', kind: random_walk, value: {sigma_w}}}, "
                          f"{{connection: ctrl.q, kind: quantization, value: {q}}}", seconds=3.0)
    seen, src = _seen(cols, "ctrl.rpy[1]")
    np.testing.assert_array_equal(seen, src + 0.05)
    walk = np.subtract(*_seen(cols, "ctrl.rpy[2]"))
    assert np.std(np.diff(walk)) == pytest.approx(sigma_w * math.sqrt(h), rel=0.05)
    qv, src = _seen(cols, "ctrl.q")
    np.testing.assert_allclose(qv / q, np.round(qv / q), atol=1e-9)
    assert np.abs(qv - src).max() <= q / 2 + 1e-12
    _, python, _ = _run("{connection: 'ctrl.rpy[1]', kind: bias, value: 0.05}, "
                        f"{{connection: 'ctrl.rpy[2]', kind: random_walk, value: {sigma_w}}}, "
                        f"{{connection: ctrl.q, kind: quantization, value: {q}}}", native=False, seconds=3.0)
    assert python.tobytes() == table.tobytes()


def test_models_off_are_todays_run():
    _, plain, _ = _run()
    _, zero, _ = _run("{connection: ctrl.rpy, kind: noise, value: 0.0}, {connection: ctrl.rpy, kind: delay, value: 0}")
    assert plain.tobytes() == zero.tobytes()


def test_everything_on_is_the_same_on_both_backends():
    models = ", ".join(f"{{connection: ctrl.{s}, kind: {k}, value: {v}}}" for s in ("rpy", "q", "dq")
                       for k, v in (("noise", 0.001), ("delay", 2), ("quantization", 0.0005)))
    act = "robot.actuator={no_load_speed: [20, 20, 15], lag: 0.004, delay: 1}"
    _, a, ra = _run(models, act, "events=[{time: 1.0, target: plant, action: push, force: [0, 60, 0], "
                    "duration: 0.1}]", seconds=3.0)
    _, b, rb = _run(models, act, "events=[{time: 1.0, target: plant, action: push, force: [0, 60, 0], "
                    "duration: 0.1}]", native=False, seconds=3.0)
    assert (ra.backend, rb.backend) == ("native", "python")
    assert a.tobytes() == b.tobytes()


# --------------------------------------------------------------------------------------------- actuator
def _plants(**actuator):
    return [Plant(native=n, actuator=actuator) for n in (True, False)]


def test_actuator_lag_and_delay_on_the_command():
    h, lag, d = 0.001, 0.01, 3
    for p in _plants(lag=lag, delay=d):
        cmd = np.full(12, 2.0)
        got = []
        for _ in range(40):
            p.set_tau(cmd)
            p.step()
            got.append(p.read("tau")[0])
        a = 1.0 - math.exp(-h / lag)
        want = [0.0] * d + [2.0 * (1.0 - (1.0 - a) ** (k + 1)) for k in range(40 - d)]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)


def test_actuator_torque_speed_line():
    w0 = 5.0
    for p in _plants(no_load_speed=w0):
        tau_max = p._tau_max
        for _ in range(200):
            cmd = np.where(np.arange(12) % 3 == 2, -tau_max, tau_max)  # full torque: the joints speed up
            p.set_tau(cmd)
            dq = p.read("dq").copy()
            p.step()
            tau = p.read("tau")
            driving = tau * dq > 0
            assert np.all(np.abs(tau[driving]) <= tau_max[driving] * np.maximum(0, 1 - np.abs(dq[driving]) / w0)
                          + 1e-12)
        assert np.abs(p.read("tau")).max() < tau_max.max()  # the line did bind


def test_actuator_state_round_trips():
    p, = _plants(lag=0.02, delay=4)[:1]
    for k in range(50):
        p.set_tau(np.full(12, math.sin(0.1 * k)))
        p.step()
    s = p.save_state()
    ref = []
    for _ in range(30):
        p.step()
        ref.append(p.outputs.copy())
    p.restore_state(s)
    for r in ref:
        p.step()
        np.testing.assert_array_equal(p.outputs, r)


# ---------------------------------------------------------------------------------------------- bad models
@pytest.mark.parametrize("text,field,words", [
    ("sensors: [{connection: ctrl.rpy, kind: noise, value: -0.1}]\n", "sensors[0].value", ">= 0"),
    ("sensors: [{connection: ctrl.rpy, kind: delay, value: -2}]\n", "sensors[0].value", "whole number"),
    ("sensors: [{connection: ctrl.rpy, kind: delay, value: 1.5}]\n", "sensors[0].value", "whole number"),
    ("sensors: [{connection: ctrl.rpy, kind: jitter, value: 1}]\n", "sensors[0].kind", "noise"),
    ("sensors: [{connection: ctrl.rpy, kind: noise, value: [1, 2]}]\n", "sensors[0].value", "3 elements"),
    ("sensors: [{connection: ctrl.nothing, kind: noise, value: 0.1}]\n", "sensors[0].connection", "nothing"),
    ("sensors: [{connection: plant.tau, kind: noise, value: 0.1}]\n", "sensors[0].connection", "robot.actuator"),
    ("auto_connect: false\nconnections: ['ctrl.tau -> plant.tau']\n"
     "sensors: [{connection: ctrl.rpy, kind: noise, value: 0.1}]\n", "sensors[0].connection", "not driven"),
    ("sensors: [{connection: ctrl.rpy, kind: noise, value: 0.1}, {connection: 'ctrl.rpy[2]', kind: noise, "
     "value: 0.1}]\n", "sensors[1].kind", "already has a noise model"),
    ("robot: {actuator: {lag: -0.01}}\n", "robot.actuator.lag", "0"),
    ("robot: {actuator: {delay: 3.5}}\n", "robot.actuator.delay", "integer"),
    ("robot: {actuator: {no_load_speed: [1, 2]}}\n", "robot.actuator.no_load_speed", "3"),
    ("robot: {actuator: {no_load_speed: 0}}\n", "robot.actuator.no_load_speed", "> 0"),
])
def test_bad_models_exit_2_naming_the_field(capsys, tmp_path, text, field, words):
    p = tmp_path / "s.yaml"
    p.write_text(f"base: {FLAT}\nduration: 0.05\n" + text)
    code = main(["run", str(p), "--out", str(tmp_path / "out"), "--no-report", "-q"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert f": {field}: " in err and words in err, err
    assert not (tmp_path / "out").exists()


def test_models_are_part_of_a_checkpoint(tmp_path):
    """Their state is in the checkpoint (byte-identical resume: tests/test_checkpoint.py)."""
    code = main(["run", str(FLAT), "--set", "duration=0.5", "--set",
                 "sensors=[{connection: ctrl.rpy, kind: noise, value: 0.01}]", "--checkpoint-at", "0.2",
                 "--out", str(tmp_path / "out"), "--no-report", "-q"])
    assert code == 0 and (tmp_path / "out" / "checkpoint-0.2s.ckpt").is_file()
