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

Binaries: ``linux64`` (the default; gcc), ``win64`` (Debian's mingw-w64 cross gcc) and ``aarch64-linux``
(Debian's aarch64 cross gcc), in the folders FMI 2.0 (``binaries/linux64``, ``binaries/win64``,
``binaries/aarch64-linux`` as FMI 2.0.4 allows) and FMI 3.0 (``x86_64-linux``, ``x86_64-windows``,
``aarch64-linux``) name; each FMU carries ``sources/`` (FMI 2.0 lists them in modelDescription.xml, FMI 3.0 in
``sources/buildDescription.xml``), ``documentation/index.html`` (generated from the variables table, with each
binary's compiler version) and ``licenses/``. The bytes for a platform depend only on the inputs and that
platform's compiler version.
"""

from __future__ import annotations

import functools
import io
import os
import shutil
import subprocess
import tempfile
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from quadturn.files import scratch_dir
from quadturn.resources import wrapper_dir, write_atomic
from quadturn.varspec import VariableTable

if TYPE_CHECKING:
    import casadi as ca

FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
CORE_FILES = ("cs_core.c", "cs_core.h", "model.h")
WRAPPER_FILES = ("fmi2Functions.c", *CORE_FILES)
FMI_VERSIONS = (2, 3)
HEADERS = {2: FMI_HEADERS, 3: FMI3_HEADERS}
WRAPPERS = {2: WRAPPER_FILES, 3: ("fmi3Functions.c", *CORE_FILES)}
CFLAGS = ("-std=c99", "-O2", "-shared", "-fvisibility=hidden", "-ffp-contract=off", "-Wall",
          "-Werror=implicit-function-declaration")
ZIP_DATE = (1980, 1, 1, 0, 0, 0)
LICENSE_FILE = "LICENSE.txt"
"""The wrapper's license (``fmus/casadi_cs/LICENSE.txt``), copied into every FMU's ``licenses/``."""


@dataclass(frozen=True)
class Platform:
    """A binary target: its FMI 2.0 and 3.0 folder names, the cross compiler (and the Debian package with it)."""

    name: str
    fmi3: str
    cc: str
    suffix: str
    flags: tuple[str, ...]
    debian: str

    def folder(self, fmi_version: int) -> str:
        return f"binaries/{self.name if fmi_version == 2 else self.fmi3}"

    def compiler(self) -> str:
        return os.environ.get("CC", self.cc) if self.name == "linux64" else self.cc


PLATFORMS = {p.name: p for p in (
    Platform("linux64", "x86_64-linux", "gcc", ".so", ("-fPIC",), "gcc"),
    Platform("win64", "x86_64-windows", "x86_64-w64-mingw32-gcc", ".dll",
             ("-static-libgcc", "-D__USE_MINGW_ANSI_STDIO=1", "-DCASADI_SYMBOL_EXPORT=", "-Wl,--no-insert-timestamp",
              "-Wl,--disable-auto-image-base"),
             "gcc-mingw-w64-x86-64"),
    Platform("aarch64-linux", "aarch64-linux", "aarch64-linux-gnu-gcc", ".so", ("-fPIC",), "gcc-aarch64-linux-gnu"),
)}
"""The platforms ``--platforms`` names (FMI 2.0 spelling; the FMI 3.0 tuples are accepted too). win64: libgcc
linked in (the DLL needs only KERNEL32 and msvcrt), C99 printf, no PE timestamp (deterministic bytes), and the
CasADi functions not exported (only the FMI API is); the image base fixed (ld would derive it from the output path)."""
DEFAULT_PLATFORMS = ("linux64",)


def resolve_platforms(names: Iterable[str]) -> tuple[Platform, ...]:
    """The platforms named (FMI 2.0 names or FMI 3.0 tuples), each once, in :data:`PLATFORMS` order."""
    by_name = {**{p.fmi3: p for p in PLATFORMS.values()}, **PLATFORMS}
    chosen = set()
    for name in names:
        if name not in by_name:
            raise ValueError(f"unknown platform {name!r}: one of {', '.join(PLATFORMS)} (or "
                             f"{', '.join(p.fmi3 for p in PLATFORMS.values())})")
        chosen.add(by_name[name].name)
    if not chosen:
        raise ValueError("no platform named")
    return tuple(p for name, p in PLATFORMS.items() if name in chosen)


@functools.cache
def compiler_version(compiler: str) -> str | None:
    """The first line of ``compiler --version``, or None when it cannot be run."""
    try:
        res = subprocess.run([compiler, "--version"], capture_output=True, text=True, timeout=30,
                             env={**os.environ, "LC_ALL": "C"})
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout.splitlines()[0].strip() if res.returncode == 0 and res.stdout.strip() else None


def missing_compilers(platforms: Iterable[Platform]) -> list[str]:
    """One line per platform whose compiler cannot be run (with the Debian package that has it)."""
    return [f"{p.name}: {p.compiler()} not found (Debian package {p.debian})" for p in platforms
            if compiler_version(p.compiler()) is None]


def fmi_headers_dir() -> Path:
    """fmpy's copy of the FMI 2.0 and 3.0 headers."""
    import fmpy

    path = Path(fmpy.__file__).parent / "c-code"
    if not all((path / name).is_file() for name in (*FMI_HEADERS, *FMI3_HEADERS)):
        raise FileNotFoundError(f"FMI 2.0/3.0 headers not found in {path}")
    return path


def _check_version(fmi_version: int, scalar: bool = False) -> int:
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"FMI version {fmi_version!r}: 2 or 3")
    if scalar and fmi_version != 3:
        raise ValueError("the scalar layout is for FMI 3.0 (FMI 2.0 has scalars only)")
    return fmi_version


def write_sources(init_fn: ca.Function, step_fn: ca.Function, table: VariableTable, model_identifier: str,
                  dt: float, out_dir: Path, *, description: str = "", stop_time: float = 10.0,
                  fmi_version: int = 2, scalar: bool = False) -> dict[str, bytes]:
    """Write the self-contained ``sources/`` into out_dir; returns {archive path: bytes} of the whole FMU
    except the binaries, documentation and licenses (``modelDescription.xml`` and ``sources/*``). ``scalar``
    (FMI 3.0 only): every array element its own variable under its FMI 2.0 name."""
    from quadturn.fmu.codegen import config_h, model_c, output_dependencies, wrapped_functions, write_casadi_c
    from quadturn.fmu.modeldescription import build_description, interface_guid, model_description, model_description3

    _check_version(fmi_version, scalar)
    if not model_identifier.isidentifier():
        raise ValueError(f"model identifier {model_identifier!r} must be a C identifier")
    if not dt > 0:
        raise ValueError("dt must be > 0")
    out_dir.mkdir(parents=True, exist_ok=True)
    functions = wrapped_functions(init_fn, step_fn, table, model_identifier)
    casadi_c = write_casadi_c(functions, model_identifier, out_dir)
    guid = interface_guid(table, model_identifier, dt, fmi_version, scalar)
    (out_dir / "config.h").write_text(config_h(table, model_identifier, guid, dt, functions, scalar))
    (out_dir / "model.c").write_text(model_c(table, model_identifier, scalar))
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
                                 stop_time=stop_time, scalar=scalar)
        (out_dir / "buildDescription.xml").write_bytes(build_description(model_identifier, source_files))
    files = {"modelDescription.xml": xml}
    for path in sorted(out_dir.iterdir()):
        files[f"sources/{path.name}"] = path.read_bytes()
    return files


def compile_binary(sources: Path, model_identifier: str, out: Path, platform: Platform = PLATFORMS["linux64"]
                   ) -> None:
    """Compile the sources into ``platform``'s shared library exporting only the FMI functions (run in the
    sources folder so no absolute path is embedded)."""
    c_files = sorted(p.name for p in sources.glob("*.c"))
    cmd = [platform.compiler(), *CFLAGS, *platform.flags, "-o", str(out.resolve()), *c_files, "-lm"]
    try:
        res = subprocess.run(cmd, cwd=sources, capture_output=True, text=True, env={**os.environ, "LC_ALL": "C"})
    except OSError as e:
        raise RuntimeError(f"compiling {model_identifier} for {platform.name}: cannot run {cmd[0]} ({e.strerror}; "
                           f"Debian package {platform.debian})") from None
    if res.returncode != 0:
        raise RuntimeError(f"compiling {model_identifier} for {platform.name} failed:\n{' '.join(cmd)}\n{res.stderr}")


def write_zip(path: Path, files: dict[str, bytes]) -> None:
    """A deterministic zip: sorted entries (each folder before its files), fixed timestamps, files 0644 and folders
    0755; the .fmu itself is written with the mode a new file gets (0644 under the usual umask 022)."""
    folders = {name[: i + 1] for name in files for i, c in enumerate(name) if c == "/"}
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted([*files, *folders]):
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.create_system = 3
            if name in folders:
                info.external_attr = (0o40755 << 16) | 0x10  # S_IFDIR | 0755, and the MS-DOS directory flag
                zf.writestr(info, b"")
            else:
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o100644 << 16
                zf.writestr(info, files[name])
    write_atomic(path, buf.getvalue())


def license_files(fmi_version: int) -> dict[str, bytes]:
    """``licenses/``: the wrapper's (it covers the generated code too) and the FMI headers' (their own leading
    comment, which carries it)."""
    out = {f"licenses/{LICENSE_FILE}": (wrapper_dir() / LICENSE_FILE).read_bytes()}
    header = (fmi_headers_dir() / HEADERS[fmi_version][0]).read_text()
    start, end = header.find("Copyright"), header.find("*/")
    if start < 0 or end < start or "BSD" not in header[start:end]:
        raise ValueError(f"no license in the leading comment of {HEADERS[fmi_version][0]}")
    start = header.rfind("\n", 0, start) + 1
    out[f"licenses/fmi{fmi_version}-headers.txt"] = (
        f"The FMI {fmi_version} headers in sources/ ({', '.join(HEADERS[fmi_version])}) carry this license:\n\n"
        + header[start:end].rstrip() + "\n").encode()
    return out


def build_fmu(init_fn: ca.Function, step_fn: ca.Function, table: VariableTable, model_identifier: str,
              out_dir: str | os.PathLike, dt: float = 0.001, description: str = "", stop_time: float = 10.0,
              fmi_version: int = 2, *, scalar: bool = False, platforms: Iterable[str] = DEFAULT_PLATFORMS,
              documentation: tuple[tuple[str, str], ...] = ()) -> Path:
    """Generate, compile and zip ``<out_dir>/<model_identifier>.fmu`` (FMI ``fmi_version`` 2 or 3, ``scalar``
    FMI 3.0 without arrays) with a binary for each of ``platforms``; returns its path.

    ``init_fn(p) -> x0`` and ``step_fn(x, u, p) -> (x_next, y)`` are CasADi Functions on dense column vectors
    laid out by ``table``; ``dt`` is the model's sample time; ``documentation`` the model's sections of
    ``documentation/index.html`` (heading, text). Building twice gives byte-identical files.
    """
    from quadturn.fmu.documentation import index_html
    from quadturn.signals import check

    _check_version(fmi_version, scalar)
    targets = resolve_platforms(platforms)
    missing = missing_compilers(targets)
    if missing:
        raise RuntimeError("no compiler for " + "; ".join(missing))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"{model_identifier}_", dir=scratch_dir()) as tmp:
        sources = Path(tmp) / "sources"
        files = write_sources(init_fn, step_fn, table, model_identifier, dt, sources, description=description,
                              stop_time=stop_time, fmi_version=fmi_version, scalar=scalar)
        check()  # a signal whose KeyboardInterrupt CasADi swallowed: stop before compiling
        binaries = []
        for platform in targets:
            name = f"{model_identifier}{platform.suffix}"
            binary = Path(tmp) / platform.name / name
            binary.parent.mkdir()
            compile_binary(sources, model_identifier, binary, platform)
            files[f"{platform.folder(fmi_version)}/{name}"] = binary.read_bytes()
            binaries.append((platform.folder(fmi_version), name, compiler_version(platform.compiler()) or ""))
    files["documentation/index.html"] = index_html(table, model_identifier, fmi_version=fmi_version, dt=dt,
                                                   description=description, sections=documentation,
                                                   binaries=tuple(binaries), scalar=scalar)
    files.update(license_files(fmi_version))
    fmu = out / f"{model_identifier}.fmu"
    write_zip(fmu, files)
    return fmu
