"""``quadturn fmu crosscheck``: the controller FMU as a Modelica Association FMI cross-check kit.

Layout (rules of modelica/fmi-cross-check): ``fmus/2.0/cs/<platform>/quadturn/<version>/<model>/`` with
``<model>.fmu``, ``<model>_in.csv`` (the inputs, time first), ``<model>_ref.csv`` (at most 10 outputs, comma
separated, time first, names quoted as in modelDescription.xml), ``<model>_ref.opt`` (StartTime, StopTime,
StepSize, RelTol), ``ReadMe.md`` and, where the FMU Compliance Checker (``fmuCheck.<platform>``) is installed, its
log. An importer simulates ``<model>.fmu`` with the inputs and options and compares with ``_ref.csv``.

Three experiments, each its own model folder (the cross-check sets no parameters, so each FMU carries its
experiment's parameters as start values): the paper's gait straight, a 1.5 m left turn (the FMU's defaults), and
a parameter change (fixed impedance, a 2 m right turn, a shorter stride). The inputs are synthetic sensor signals
of a trunk following the commanded path (:func:`sensor_inputs`), sampled on the communication grid, so any
importer that sets inputs at communication points uses exactly these values; the reference is fmpy's simulation
of the same FMU with them.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np

from quadturn.robot import LEGS

STOP_TIME = 10.0
STEP = 0.01
"""Communication step of the experiments (s): 10 controller samples per step; the inputs are sampled on it."""
OUTPUTS = ("tau[1]", "tau[2]", "tau[3]", "q_ref[2]", "q_ref[3]", "delta[1]", "K_imp[1]", "theta_b", "phase",
           "kappa")
"""The 10 outputs of ``_ref.csv`` (the rules advise at most 10): the left fore leg's torques and targets, its
admittance offset and stiffness, the bank angle, the gait phase and the curvature in use."""


@dataclasses.dataclass(frozen=True)
class Experiment:
    model: str
    title: str
    parameters: dict[str, float]
    radius: float
    direction: int


EXPERIMENTS = (
    Experiment("quadturn_ctrl_straight", "the paper's trot (proposed mode), straight", {"turn_dir": 0}, 0.0, 0),
    Experiment("quadturn_ctrl_turn", "the paper's trot (proposed mode), 1.5 m left turn (the FMU's defaults)", {},
               1.5, 1),
    Experiment("quadturn_ctrl_params", "a parameter change: fixed impedance (mode 0), 2 m right turn, stride "
               "0.08 m", {"mode": 0, "radius": 2.0, "turn_dir": -1, "stride": 0.08}, 2.0, -1),
)


def sensor_inputs(t: np.ndarray, table, radius: float, direction: int, speed: float = 0.1) -> np.ndarray:
    """Synthetic sensor values (rows: times) in the table's input order: the trunk on the commanded circle (a line
    for direction 0) at ``speed``, a small roll and pitch oscillation, the joints about a standing pose with a
    trot-phase oscillation and each foot's normal force over its stance (LF+RH and RF+LH in antiphase)."""
    t = np.asarray(t, dtype=float)
    cols: dict[str, np.ndarray] = {}
    if direction == 0:
        x, y, yaw, w = speed * t, np.zeros_like(t), np.zeros_like(t), 0.0
    else:
        w = direction * speed / radius
        x, y, yaw = radius * np.sin(abs(w) * t), direction * radius * (1 - np.cos(w * t)), w * t
    cols["pos"] = np.column_stack([x, y, np.full_like(t, 0.38)])
    cols["rpy"] = np.column_stack([0.02 * np.sin(2 * np.pi * t), 0.01 * np.cos(3 * t), yaw])
    cols["rpy_rate"] = np.column_stack([0.04 * np.pi * np.cos(2 * np.pi * t), -0.03 * np.sin(3 * t),
                                        np.full_like(t, w)])
    legs = len(LEGS)
    cols["q"] = np.tile([0.0, 0.61, -1.22], legs)[None, :] + 0.05 * np.sin(5 * t)[:, None]
    cols["dq"] = np.repeat((0.25 * np.cos(5 * t))[:, None], 3 * legs, axis=1)
    offsets = (-math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2)
    cols["f_n"] = np.column_stack([236.0 * np.maximum(0.0, -np.cos(2 * np.pi * t + a)) for a in offsets])
    return np.column_stack([cols[v.name] for v in table.of("input")])


def _csv(path: Path, names: list[str], rows: np.ndarray) -> None:
    lines = [",".join(['"time"', *(f'"{n}"' for n in names)])]
    lines += [",".join(repr(float(x)) for x in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")


def _inputs(table, e: Experiment) -> tuple[list[str], np.ndarray]:
    t = np.round(np.arange(round(STOP_TIME / STEP) + 1) * STEP, 12)
    names = [n for v in table.of("input") for n in v.scalar_names()]
    return names, np.column_stack([t, sensor_inputs(t, table, e.radius, e.direction)])


def simulate(fmu: Path, in_csv: Path) -> tuple[list[str], np.ndarray]:
    """fmpy's simulation of ``fmu`` over the experiment with the inputs of ``in_csv``: (output names, rows of time
    and :data:`OUTPUTS`); the times rounded to 12 decimals (fmpy's sum of steps: 0.30000000000000004)."""
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    res = simulate_fmu(str(fmu.resolve()), start_time=0.0, stop_time=STOP_TIME, output_interval=STEP,
                       input=read_csv(str(in_csv)), output=list(OUTPUTS), validate=False)
    return list(OUTPUTS), np.column_stack([np.round(res["time"], 12), *(res[n] for n in OUTPUTS)])


def _compliance(fmu: Path, folder: Path, model: str, platform: str) -> str:
    """Run the FMU Compliance Checker where installed; the ReadMe's line about it."""
    exe = shutil.which(f"fmuCheck.{platform}") or shutil.which("fmuCheck")
    if exe is None:
        return "The FMU Compliance Checker (fmuCheck) was not installed where this kit was written: no log."
    res = subprocess.run([exe, "-h", str(STEP), "-s", str(STOP_TIME), "-i", f"{model}_in.csv", "-o",
                          f"{model}_cc.csv", "-l", "3", fmu.name], cwd=folder, capture_output=True, text=True,
                         timeout=600)
    (folder / f"{model}_cc.log").write_text(res.stdout + res.stderr)
    return f"FMU Compliance Checker: `{Path(exe).name}` exit code {res.returncode}, log in `{model}_cc.log`."


def write_kit(out: Path, platforms: tuple[str, ...] = ("linux64",)) -> list[Path]:
    """Write the kit under ``out`` (which must not hold an earlier kit's files: the caller stages it); returns the
    model folders."""
    import fmpy

    from quadturn import __version__
    from quadturn.controller.step import table
    from quadturn.fmu.controller_fmu import build_controller_fmu

    folders = []
    base = table()
    for e in EXPERIMENTS:
        names, rows = _inputs(base, e)
        for platform in platforms:
            folder = out / "fmus" / "2.0" / "cs" / platform / "quadturn" / __version__ / e.model
            folder.mkdir(parents=True)
            fmu = build_controller_fmu(folder, STOP_TIME, 2, platforms=(platform,), starts=e.parameters)
            fmu = fmu.rename(folder / f"{e.model}.fmu")
            _csv(folder / f"{e.model}_in.csv", names, rows)
            (folder / f"{e.model}_ref.opt").write_text(
                f"StartTime, 0.0\nStopTime, {STOP_TIME!r}\nStepSize, {STEP!r}\nRelTol, 1e-4\n")
            if platform == "linux64":
                out_names, ref = simulate(fmu, folder / f"{e.model}_in.csv")
                _csv(folder / f"{e.model}_ref.csv", out_names, ref)
                how = f"simulated with FMPy {fmpy.__version__} on linux64"
            else:
                linux = out / "fmus" / "2.0" / "cs" / "linux64" / "quadturn" / __version__ / e.model
                shutil.copyfile(linux / f"{e.model}_ref.csv", folder / f"{e.model}_ref.csv")
                how = ("linux64's reference (this platform's binary was checked against linux64's by quadturn's "
                       "tests: aarch64-linux bit for bit, win64 within 1e-10)")
            cc = _compliance(fmu, folder, e.model, platform)
            params = ", ".join(f"{k} = {v}" for k, v in e.parameters.items()) or "none (the FMU's defaults)"
            (folder / "ReadMe.md").write_text(
                f"# {e.model}\n\nquadturn {__version__}: the turning controller of Lee & Park, \"Turning Control "
                f"for Quadruped Robots in Trotting on Irregular Terrain\", as an FMI 2.0 Co-Simulation FMU "
                f"(model identifier quadturn_ctrl; `documentation/index.html` inside the FMU describes every "
                f"variable).\n\nExperiment: {e.title}. Parameters changed from the controller's defaults (as the "
                f"FMU's start values): {params}.\n\nInputs (`{e.model}_in.csv`): "
                f"synthetic sensor signals of a trunk following the commanded path, every {STEP} s, the "
                f"communication step; set them at each communication point. Reference (`{e.model}_ref.csv`): "
                f"{', '.join(OUTPUTS)} every {STEP} s, {how}. Options in `{e.model}_ref.opt`.\n\n{cc}\n")
            folders.append(folder)
    return folders

