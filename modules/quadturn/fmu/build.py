"""Build an FMI 2.0 or FMI 3.0 Co-Simulation FMU from a CasADi step function and its variables table.

Policies of the generated FMU (implemented once in ``fmus/casadi_cs/cs_core.c``, for both versions):

- The model samples at ``t0 + k*dt``. ``DoStep(t, h)`` runs every pending substep so that
  ``floor((t + h - t0)/dt + 1e-6)`` substeps have run in total: a step that is not a whole multiple of ``dt``
  carries its remainder into the next step (time stays exact, no drift); a step shorter than ``dt`` may run no
  substep and hold the outputs.
- Outputs are ``step(x_prev, u, p).y``: ``x_prev`` is the state before the last substep (``init(p)`` after
  initialisation), ``u`` and ``p`` the current values (recomputed lazily after a set). Directional derivatives
  (CasADi forward mode) and, in FMI 3.0, adjoint derivatives (reverse mode) of the outputs w.r.t. inputs and
  tunable parameters are taken at exactly this point.
- NaN, inf or out-of-[min, max] values return Discard (the instance is unchanged); illegal call sequences,
  unknown value references, type mismatches, wrong value counts and setting a fixed parameter after
  initialisation return Error (instance unchanged). Both are logged.
- Values that cannot be represented return Error (logged, instance unchanged): times where doubles are
  coarser than a quarter of ``1e-6*dt`` (startTime, stopTime, ``t + h``; e.g. ``h >= 9.3e15`` or
  ``startTime=1e300``), a step that does not advance time, ``t`` off the FMU time by more than ``1e-6*dt``,
  NaN/inf/non-positive ``h`` or tolerance, non-finite derivative seeds. A long step is not refused.
- FMU states belong to their instance; a serialized state (version 2) carries a header with the GUID
  (instantiation token) and an FNV-1a 64 checksum, and deserializing or setting refuses any state the FMU
  cannot reach (see ``fmus/casadi_cs/README.md``).

FMI 2.0 puts the binary in ``binaries/linux64/`` and lists the sources in modelDescription.xml; FMI 3.0 puts it
in ``binaries/x86_64-linux/`` and lists them in ``sources/buildDescription.xml``.
"""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

import casadi as ca

from quadturn.files import scratch_dir
from quadturn.fmu.codegen import config_h, model_c, output_dependencies, wrapped_functions, write_casadi_c
from quadturn.fmu.modeldescription import build_description, interface_guid, model_description, model_description3
from quadturn.resources import wrapper_dir, write_atomic
from quadturn.varspec import VariableTable

FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
CORE_FILES = ("cs_core.c", "cs_core.h", "model.h")
WRAPPER_FILES = ("fmi2Functions.c", *CORE_FILES)
FMI_VERSIONS = (2, 3)
HEADERS = {2: FMI_HEADERS, 3: FMI3_HEADERS}
WRAPPERS = {2: WRAPPER_FILES, 3: ("fmi3Functions.c", *CORE_FILES)}
PLATFORM_DIR = {2: "binaries/linux64", 3: "binaries/x86_64-linux"}
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall",
          "-Werror=implicit-function-declaration")
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def fmi_headers_dir() -> Path:
    """fmpy's copy of the FMI 2.0 and 3.0 headers."""
    import fmpy

    path = Path(fmpy.__file__).parent / "c-code"
    if not all((path / name).is_file() for name in (*FMI_HEADERS, *FMI3_HEADERS)):
        raise FileNotFoundError(f"FMI 2.0/3.0 headers not found in {path}")
    return path


def _check_version(fmi_version: int) -> int:
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"FMI version {fmi_version!r}: 2 or 3")
    return fmi_version


def write_sources(init_fn: ca.Function, step_fn: ca.Function, table: VariableTable, model_identifier: str,
                  dt: float, out_dir: Path, *, description: str = "", stop_time: float = 10.0,
                  fmi_version: int = 2) -> dict[str, bytes]:
    """Write the self-contained ``sources/`` into out_dir; returns {archive path: bytes} of the whole FMU
    except the binary (``modelDescription.xml`` and ``sources/*``)."""
    _check_version(fmi_version)
    if not model_identifier.isidentifier():
        raise ValueError(f"model identifier {model_identifier!r} must be a C identifier")
    if not dt > 0:
        raise ValueError("dt must be > 0")
    out_dir.mkdir(parents=True, exist_ok=True)
    functions = wrapped_functions(init_fn, step_fn, table, model_identifier)
    casadi_c = write_casadi_c(functions, model_identifier, out_dir)
    guid = interface_guid(table, model_identifier, dt, fmi_version)
    (out_dir / "config.h").write_text(config_h(table, model_identifier, guid, dt, functions))
    (out_dir / "model.c").write_text(model_c(table, model_identifier))
    wrapper = wrapper_dir()
    for name in WRAPPERS[fmi_version]:
        shutil.copyfile(wrapper / name, out_dir / name)
    headers = fmi_headers_dir()
    for name in HEADERS[fmi_version]:
        shutil.copyfile(headers / name, out_dir / name)
    source_files = [WRAPPERS[fmi_version][0], "cs_core.c", "model.c", casadi_c]
    deps = output_dependencies(functions[1])
    if fmi_version == 2:
        xml = model_description(table, model_identifier, guid, dt, dependencies=deps, source_files=source_files,
                                description=description, stop_time=stop_time)
    else:
        xml = model_description3(table, model_identifier, guid, dt, dependencies=deps, description=description,
                                 stop_time=stop_time)
        (out_dir / "buildDescription.xml").write_bytes(build_description(model_identifier, source_files))
    files = {"modelDescription.xml": xml}
    for path in sorted(out_dir.iterdir()):
        files[f"sources/{path.name}"] = path.read_bytes()
    return files


def compile_binary(sources: Path, model_identifier: str, out: Path) -> None:
    """gcc the sources into a shared library exporting only the FMI functions (run in the sources folder so
    no absolute path is embedded)."""
    c_files = sorted(p.name for p in sources.glob("*.c"))
    cmd = ["gcc", *CFLAGS, "-o", str(out.resolve()), *c_files, "-lm"]
    res = subprocess.run(cmd, cwd=sources, capture_output=True, text=True, env={**os.environ, "LC_ALL": "C"})
    if res.returncode != 0:
        raise RuntimeError(f"compiling {model_identifier} failed:\n{' '.join(cmd)}\n{res.stderr}")


def write_zip(path: Path, files: dict[str, bytes]) -> None:
    """A deterministic zip: sorted entries, fixed timestamps and permissions."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            info.create_system = 3
            zf.writestr(info, files[name])
    write_atomic(path, buf.getvalue())


def build_fmu(init_fn: ca.Function, step_fn: ca.Function, table: VariableTable, model_identifier: str,
              out_dir: str | os.PathLike, dt: float = 0.001, description: str = "", stop_time: float = 10.0,
              fmi_version: int = 2) -> Path:
    """Generate, compile and zip ``<out_dir>/<model_identifier>.fmu`` (FMI ``fmi_version`` 2 or 3); returns its
    path.

    ``init_fn(p) -> x0`` and ``step_fn(x, u, p) -> (x_next, y)`` are CasADi Functions on dense column vectors
    laid out by ``table``; ``dt`` is the model's sample time. Building twice gives byte-identical files.
    """
    _check_version(fmi_version)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"{model_identifier}_", dir=scratch_dir()) as tmp:
        sources = Path(tmp) / "sources"
        files = write_sources(init_fn, step_fn, table, model_identifier, dt, sources, description=description,
                              stop_time=stop_time, fmi_version=fmi_version)
        binary = Path(tmp) / f"{model_identifier}.so"
        compile_binary(sources, model_identifier, binary)
        files[f"{PLATFORM_DIR[fmi_version]}/{model_identifier}.so"] = binary.read_bytes()
    fmu = out / f"{model_identifier}.fmu"
    write_zip(fmu, files)
    return fmu
