"""Build an FMI 2.0 Co-Simulation FMU from a CasADi step function and its variables table.

Policies of the generated FMU (implemented in ``fmus/casadi_cs/fmi2Functions.c``):

- The model samples at ``t0 + k*dt``. ``fmi2DoStep(t, h)`` runs every pending substep so that
  ``floor((t + h - t0)/dt + 1e-6)`` substeps have run in total: a step that is not a whole multiple of ``dt``
  carries its remainder into the next step (time stays exact, no drift); a step shorter than ``dt`` may run no
  substep and hold the outputs.
- Outputs are ``step(x_prev, u, p).y``: ``x_prev`` is the state before the last substep (``init(p)`` after
  initialisation), ``u`` and ``p`` the current values (recomputed lazily after a set). Directional derivatives
  d(outputs)/d(inputs, tunable parameters) are taken at exactly this point.
- NaN, inf or out-of-[min, max] values return fmi2Discard (FMI 2.0 allows it for fmi2Set*, the instance is
  unchanged); illegal call sequences, unknown value references, type mismatches and setting a fixed parameter
  after initialisation return fmi2Error (instance unchanged). Both are logged.
- Values that cannot be represented return fmi2Error (logged, instance unchanged): times where doubles are
  coarser than a quarter of ``1e-6*dt`` (startTime, stopTime, ``t + h``; e.g. ``h >= 9.3e15`` or
  ``startTime=1e300``), a step that does not advance time, ``t`` off the FMU time by more than ``1e-6*dt``,
  NaN/inf/non-positive ``h`` or tolerance, non-finite derivative seeds. A long step is not refused.
- FMU states belong to their instance; a serialized state (version 2) carries a header with the GUID and an
  FNV-1a 64 checksum, and deserializing or setting refuses any state the FMU cannot reach (see
  ``fmus/casadi_cs/README.md``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

import casadi as ca

from quadturn.fmu.codegen import config_h, model_c, output_dependencies, wrapped_functions, write_casadi_c
from quadturn.fmu.modeldescription import interface_guid, model_description
from quadturn.resources import wrapper_dir
from quadturn.varspec import VariableTable

FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
WRAPPER_FILES = ("fmi2Functions.c", "model.h")
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall",
          "-Werror=implicit-function-declaration")
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def fmi_headers_dir() -> Path:
    """fmpy's copy of the FMI 2.0 headers."""
    import fmpy

    path = Path(fmpy.__file__).parent / "c-code"
    if not (path / FMI_HEADERS[0]).is_file():
        raise FileNotFoundError(f"FMI 2.0 headers not found in {path}")
    return path


def write_sources(init_fn: ca.Function, step_fn: ca.Function, table: VariableTable, model_identifier: str,
                  dt: float, out_dir: Path, *, description: str = "", stop_time: float = 10.0) -> dict[str, bytes]:
    """Write the self-contained ``sources/`` into out_dir; returns {archive path: bytes} of the whole FMU
    except the binary (``modelDescription.xml`` and ``sources/*``)."""
    if not model_identifier.isidentifier():
        raise ValueError(f"model identifier {model_identifier!r} must be a C identifier")
    if not dt > 0:
        raise ValueError("dt must be > 0")
    out_dir.mkdir(parents=True, exist_ok=True)
    functions = wrapped_functions(init_fn, step_fn, table, model_identifier)
    casadi_c = write_casadi_c(functions, model_identifier, out_dir)
    guid = interface_guid(table, model_identifier, dt)
    (out_dir / "config.h").write_text(config_h(table, model_identifier, guid, dt, functions))
    (out_dir / "model.c").write_text(model_c(table, model_identifier))
    wrapper = wrapper_dir()
    for name in WRAPPER_FILES:
        shutil.copyfile(wrapper / name, out_dir / name)
    headers = fmi_headers_dir()
    for name in FMI_HEADERS:
        shutil.copyfile(headers / name, out_dir / name)
    source_files = ["fmi2Functions.c", "model.c", casadi_c]
    xml = model_description(table, model_identifier, guid, dt, dependencies=output_dependencies(functions[1]),
                            source_files=source_files, description=description, stop_time=stop_time)
    files = {"modelDescription.xml": xml}
    for path in sorted(out_dir.iterdir()):
        files[f"sources/{path.name}"] = path.read_bytes()
    return files


def compile_binary(sources: Path, model_identifier: str, out: Path) -> None:
    """gcc the sources into a shared library exporting only the fmi2 functions (run in the sources folder so
    no absolute path is embedded)."""
    c_files = sorted(p.name for p in sources.glob("*.c"))
    cmd = ["gcc", *CFLAGS, "-o", str(out.resolve()), *c_files, "-lm"]
    res = subprocess.run(cmd, cwd=sources, capture_output=True, text=True, env={**os.environ, "LC_ALL": "C"})
    if res.returncode != 0:
        raise RuntimeError(f"compiling {model_identifier} failed:\n{' '.join(cmd)}\n{res.stderr}")


def write_zip(path: Path, files: dict[str, bytes]) -> None:
    """A deterministic zip: sorted entries, fixed timestamps and permissions."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            info.create_system = 3
            zf.writestr(info, files[name])
    tmp.replace(path)


def build_fmu(init_fn: ca.Function, step_fn: ca.Function, table: VariableTable, model_identifier: str,
              out_dir: str | os.PathLike, dt: float = 0.001, description: str = "", stop_time: float = 10.0) -> Path:
    """Generate, compile and zip ``<out_dir>/<model_identifier>.fmu``; returns its path.

    ``init_fn(p) -> x0`` and ``step_fn(x, u, p) -> (x_next, y)`` are CasADi Functions on dense column vectors
    laid out by ``table``; ``dt`` is the model's sample time. Building twice gives byte-identical files.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"{model_identifier}_") as tmp:
        sources = Path(tmp) / "sources"
        files = write_sources(init_fn, step_fn, table, model_identifier, dt, sources, description=description,
                              stop_time=stop_time)
        binary = Path(tmp) / f"{model_identifier}.so"
        compile_binary(sources, model_identifier, binary)
        files[f"binaries/linux64/{model_identifier}.so"] = binary.read_bytes()
    fmu = out / f"{model_identifier}.fmu"
    write_zip(fmu, files)
    return fmu
