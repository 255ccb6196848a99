"""Binaries for linux64, win64 (mingw-w64, run under wine) and aarch64-linux (cross gcc, run under qemu-user).

The C host ``tests/cross_host.c``, compiled for each platform (and FMI version: the FMI 2.0 FMU and the scalar
FMI 3.0 one), replays 10 s of recorded controller inputs on that platform's binary and writes its outputs,
serialized FMU states and directional derivatives; the files are compared with linux64's. The replays run for HUNTER
and for a1 (its own FMU and inputs about its own crouch, :func:`fmu_robots.ctrl_inputs`; skipped with the install
command when example-robot-data is missing); the packaging tests (folders, validation, the DLL's bytes) for HUNTER,
whose C wrapper is every robot's. Skipped with the
reason where a cross compiler, wine or qemu is missing (``scripts/setup.sh``, which ``.ci/run`` runs, installs them
from Debian).
"""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmu_robots import ctrl_inputs, description

from quadturn import models
from quadturn.controller.variables import DT
from quadturn.fmu.build import PLATFORMS, compiler_version
from quadturn.fmu.controller_fmu import controller_fmu
from quadturn.resources import cache_dir

pytestmark = pytest.mark.slow  # cross builds and runs under wine and qemu: scripts/test.sh --all, .ci/run

ALL = ("linux64", "win64", "aarch64-linux")
HOST = Path(__file__).with_name("cross_host.c")
STEPS, EVERY = round(10.0 / DT), 1000
AARCH64_SYSROOT = Path("/usr/aarch64-linux-gnu")
WIN64_TOLERANCE = 1e-10
"""Largest |difference| allowed between the win64 DLL's outputs or derivatives and linux64's, absolute (measured
2.7e-12 N.m on tau, 4.4e-16 rad on q_ref, 1.4e-12 in a derivative: mingw-w64's libm rounds some transcendental
results differently from glibc in the last bit; see docs/how-to/fmu-in-other-tools.md)."""


def _wine() -> str | None:
    for name in ("wine64", "wine"):
        if shutil.which(name):
            return shutil.which(name)
    return "/usr/lib/wine/wine64" if os.access("/usr/lib/wine/wine64", os.X_OK) else None


def _missing(platform: str) -> str | None:
    p = PLATFORMS[platform]
    if compiler_version(p.compiler()) is None:
        return f"{p.compiler()} not installed (Debian package {p.debian})"
    if platform == "win64" and _wine() is None:
        return "wine64 not installed (Debian package wine64)"
    if platform == "aarch64-linux" and (shutil.which("qemu-aarch64") is None or not AARCH64_SYSROOT.is_dir()):
        return "qemu-aarch64 or the aarch64 sysroot not installed (Debian packages qemu-user, libc6-dev-arm64-cross)"
    return None


def _available() -> tuple[str, ...]:
    return tuple(p for p in ALL if _missing(p) is None)


@pytest.fixture(scope="module")
def fmu():
    """The FMI 2.0 controller FMU with every platform this machine can build."""
    return controller_fmu(platforms=_available())


@pytest.fixture(scope="module")
def fmu3():
    """The scalar FMI 3.0 controller FMU with every platform this machine can build (built by the CLI test
    first, when it runs)."""
    return controller_fmu(fmi_version=3, scalar=True, platforms=_available())


REPLAY_ROBOTS = [models.DEFAULT, pytest.param("a1", marks=pytest.mark.skipif(
    not models.example_robot_data(), reason=f"needs {models.INSTALL}"))]


@pytest.fixture(scope="module", params=REPLAY_ROBOTS)
def runs(request, tmp_path_factory):
    """{FMI version: ({platform: result bytes of the cross host}, nu, ny)}, from the same recorded inputs, for
    each robot of :data:`REPLAY_ROBOTS` (its FMI 2.0 and scalar FMI 3.0 FMUs with every platform built here)."""
    robot = description(request.param)
    if robot is None:
        f2, f3 = request.getfixturevalue("fmu"), request.getfixturevalue("fmu3")
    else:
        f2 = controller_fmu(robot=robot, platforms=_available())
        f3 = controller_fmu(fmi_version=3, scalar=True, robot=robot, platforms=_available())
    return {2: _runs(f2, 2, tmp_path_factory.mktemp("cross2"), robot),
            3: _runs(f3, 3, tmp_path_factory.mktemp("cross3"), robot)}


def _runs(fmu, version, work, robot=None):
    from fmpy import read_model_description

    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(work / "fmu")
    md = read_model_description(str(fmu))
    ins = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type in ("Real", "Float64")]
    np.array([ctrl_inputs(k * DT, robot) for k in range(STEPS)]).astype("<f8").tofile(work / "u.bin")
    args = [md.guid, str(STEPS), repr(DT), "u.bin", ",".join(map(str, ins)), ",".join(map(str, outs)), str(EVERY)]
    inc = [f"-I{work / 'fmu' / 'sources'}", *(["-DFMI3"] if version == 3 else [])]
    out = {}
    for platform in _available():
        p = PLATFORMS[platform]
        binary = f"{p.folder(version)}/quadturn_ctrl{p.suffix}"
        if platform == "win64":
            exe = work / "host.exe"
            build = [p.cc, "-std=c99", "-O1", *inc, "-static", "-o", str(exe), str(HOST)]
            prefix = cache_dir() / "test-wine-prefix"  # created once (~10-60 s), reused by later sessions
            env = {**os.environ, "WINEPREFIX": str(prefix), "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml="}
            run = [_wine(), str(exe), "fmu\\" + binary.replace("/", "\\")]
        else:
            exe = work / f"host-{platform}"
            build = [p.compiler(), "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-O1", *inc, "-o", str(exe), str(HOST),
                     "-ldl"]
            env = dict(os.environ)
            run = ([] if platform == "linux64" else ["qemu-aarch64", "-L", str(AARCH64_SYSROOT)]) + \
                [str(exe), "fmu/" + binary]
        subprocess.run(build, check=True, capture_output=True, text=True)
        res = subprocess.run([*run, *args, f"r-{platform}.bin"], cwd=work, env=env, capture_output=True, text=True,
                             timeout=600)
        assert res.returncode == 0, (version, platform, res.returncode, res.stderr[-2000:])
        assert res.stdout.strip() == "replay ok", platform  # its own serialized state replays its own bits
        out[platform] = (work / f"r-{platform}.bin").read_bytes()
    return out, len(ins), len(outs)


def _parse(blob: bytes, nu: int, ny: int):
    """(outputs STEPS x ny, serialized states, derivatives (checkpoints x nu x ny)) of a cross host result."""
    pos, ys, states, jacs = 0, [], [], []
    for k in range(STEPS):
        ys.append(np.frombuffer(blob, "<f8", ny, pos))
        pos += 8 * ny
        if (k + 1) % EVERY == 0:
            size = int(np.frombuffer(blob, "<u8", 1, pos)[0])
            states.append(blob[pos + 8:pos + 8 + size])
            pos += 8 + size
            jacs.append(np.frombuffer(blob, "<f8", nu * ny, pos).reshape(nu, ny))
            pos += 8 * nu * ny
    assert pos == len(blob)
    return np.array(ys), states, np.array(jacs)


def test_cli_platforms_names_and_refusals(tmp_path):
    """``--platforms`` takes FMI 2.0 names and FMI 3.0 tuples; an unknown name or a missing compiler is exit 2
    with a clear message and nothing written; FMI 3.0 puts the binaries in the tuple folders."""
    exe = Path(sys.executable).with_name("quadturn")
    res = subprocess.run([str(exe), "fmu", "build", "--platforms", "linux64,riscv", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "unknown platform 'riscv'" in res.stderr and "Traceback" not in res.stderr
    assert list(tmp_path.iterdir()) == []
    res = subprocess.run([str(exe), "fmu", "build", "--platforms", "win64", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=300, env={**os.environ, "PATH": "/nonexistent"})
    assert res.returncode == 2 and "x86_64-w64-mingw32-gcc not found" in res.stderr
    assert "gcc-mingw-w64-x86-64" in res.stderr and list(tmp_path.iterdir()) == []
    cross = _available()  # the platforms fmu3 builds: this build fills the cache for it
    tuples = [PLATFORMS[p].fmi3 for p in cross]
    res = subprocess.run([str(exe), "fmu", "build", "--fmi", "3", "--scalar", "--platforms", ",".join(tuples),
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    fmu = tmp_path / "quadturn_ctrl-fmi3-scalar.fmu"
    with zipfile.ZipFile(fmu) as zf:
        binaries = sorted(n for n in zf.namelist() if n.startswith("binaries/") and not n.endswith("/"))
    assert binaries == sorted(f"binaries/{PLATFORMS[p].fmi3}/quadturn_ctrl{PLATFORMS[p].suffix}"
                              for p in cross)
    res = subprocess.run([str(exe), "fmu", "validate", str(fmu)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr


def test_every_platform_binary_is_in_its_folder_and_the_fmu_validates(fmu):
    from quadturn.fmu.validation import info, validate

    with zipfile.ZipFile(fmu) as zf:
        names = set(zf.namelist())
        page = zf.read("documentation/index.html").decode()
    for platform in _available():
        p = PLATFORMS[platform]
        assert f"{p.folder(2)}/quadturn_ctrl{p.suffix}" in names
        assert compiler_version(p.compiler()) in page  # the compiler of each binary is stated in the FMU
    assert validate(fmu) == []
    binaries = next(line for line in info(fmu).splitlines() if line.startswith("binaries"))
    assert binaries.split(None, 1)[1] == ", ".join(sorted(f"{PLATFORMS[p].name}/quadturn_ctrl{PLATFORMS[p].suffix}"
                                                          for p in _available()))


def test_scalar_fmi3_gives_the_fmi2_bits_on_linux64(runs):
    """The same outputs and derivatives through fmi3 calls on the scalar FMI 3.0 FMU (its states differ: they
    carry its instantiation token)."""
    (a2, nu, ny), (a3, nu3, ny3) = runs[2], runs[3]
    assert (nu, ny) == (nu3, ny3)
    (y2, s2, j2), (y3, s3, j3) = _parse(a2["linux64"], nu, ny), _parse(a3["linux64"], nu, ny)
    assert y2.tobytes() == y3.tobytes() and j2.tobytes() == j3.tobytes()
    assert [len(s) for s in s2] == [len(s) for s in s3] and s2[0] != s3[0]


@pytest.mark.skipif(_missing("aarch64-linux") is not None, reason=str(_missing("aarch64-linux")))
@pytest.mark.parametrize("version", [2, 3])
def test_aarch64_binary_gives_linux64_bits_under_qemu(runs, version):
    out, nu, ny = runs[version]
    assert out["aarch64-linux"] == out["linux64"]  # outputs, state bytes and derivatives, bit for bit
    y, states, jacs = _parse(out["linux64"], nu, ny)
    assert np.ptp(y[:, 0]) > 1.0 and len(states) == STEPS // EVERY and np.count_nonzero(jacs) > 100


@pytest.mark.skipif(_missing("win64") is not None, reason=str(_missing("win64")))
@pytest.mark.parametrize("version", [2, 3])
def test_win64_dll_under_wine_matches_linux64_within_libm_rounding(runs, version):
    """Not bit for bit: the outputs and derivatives differ by at most WIN64_TOLERANCE, the serialized states have
    the same layout (size, header) and hold the same integer fields; see WIN64_TOLERANCE for why."""
    out, nu, ny = runs[version]
    (ya, sa, ja), (yb, sb, jb) = _parse(out["linux64"], nu, ny), _parse(out["win64"], nu, ny)
    assert np.max(np.abs(ya - yb)) <= WIN64_TOLERANCE and np.max(np.abs(ja - jb)) <= WIN64_TOLERANCE
    assert np.max(np.abs(ya)) > 1.0 and np.count_nonzero(ja) > 100
    header = 12 + 64  # magic, version, body size, GUID
    for a, b in zip(sa, sb, strict=True):
        assert len(a) == len(b) and a[:header] == b[:header]
        assert a[header:header + 32] == b[header:header + 32]  # phase, dirty, start time, time, substep count


@pytest.mark.skipif(_missing("win64") is not None, reason=str(_missing("win64")))
def test_win64_dll_bytes_are_deterministic(fmu, tmp_path):
    """No PE timestamp, no path, no image base from the path: the FMU's sources compiled again elsewhere give the
    same DLL, which needs only Windows' own DLLs and exports only the FMI 2.0 API."""
    from quadturn.fmu.build import compile_binary

    name = f"{PLATFORMS['win64'].folder(2)}/quadturn_ctrl.dll"
    with zipfile.ZipFile(fmu) as zf:
        for member in zf.namelist():
            if member.startswith("sources/") and not member.endswith("/"):
                (tmp_path / "elsewhere" / member).parent.mkdir(parents=True, exist_ok=True)
                (tmp_path / "elsewhere" / member).write_bytes(zf.read(member))
        original = zf.read(name)
    again = tmp_path / "other" / "quadturn_ctrl.dll"
    again.parent.mkdir()
    compile_binary(tmp_path / "elsewhere" / "sources", "quadturn_ctrl", again, PLATFORMS["win64"])
    assert again.read_bytes() == original
    dump = subprocess.run(["x86_64-w64-mingw32-objdump", "-p", str(again)], capture_output=True, text=True,
                          check=True).stdout
    dlls = sorted(line.split()[-1] for line in dump.splitlines() if "DLL Name:" in line)
    assert dlls == ["KERNEL32.dll", "msvcrt.dll"]  # libgcc linked in: nothing to ship beside the DLL
    exported = dump.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0].split()
    names = {w for w in exported if w.startswith(("fmi2", "quadturn"))}
    assert len(names) == 44 and all(n.startswith("fmi2") for n in names)  # the FMI 2.0 API only


def test_cache_key_holds_each_platforms_compiler_version(monkeypatch):
    from quadturn.fmu import build
    from quadturn.fmu import controller_fmu as cf

    a = cf.source_key(platforms=("linux64", "win64"))
    assert a != cf.source_key() and a == cf.source_key(platforms=("win64", "x86_64-linux"))
    real = build.compiler_version
    monkeypatch.setattr(cf, "compiler_version",
                        lambda cc: "x86_64-w64-mingw32-gcc 99" if cc == "x86_64-w64-mingw32-gcc" else real(cc))
    assert cf.source_key(platforms=("linux64", "win64")) != a
    assert cf.source_key() == cf.source_key(platforms=("linux64",))
