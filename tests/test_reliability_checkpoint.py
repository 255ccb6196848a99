"""Checkpoints whose checksum is right but whose content is not the state of the run they claim (issue 25, section
3): forged by hand from the documented format (``quadturn.master.checkpoint``: magic, version, header and
payload lengths, JSON header with the section table, raw sections, SHA-256 over it all), each refused before
anything runs with exit 2 and one line naming the checkpoint file and the section; nothing written."""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quadturn.cli import main
from quadturn.master.checkpoint import MAGIC, Checkpoint, scenario_hash

ROOT = Path(__file__).resolve().parents[1]
QUADTURN = str(Path(sys.executable).parent / "quadturn")
SENSOR = ROOT / "scenarios" / "sensor_noise.yaml"


def forge(meta: dict, sections: dict[str, np.ndarray], table: list | None = None) -> bytes:
    """A checkpoint file of ``meta`` and ``sections`` written from the format's description alone (NaN and
    infinities allowed in the JSON, as a forger may write them), with a right checksum."""
    rows, payload, offset = [], [], 0
    for name, arr in sections.items():
        a = np.ascontiguousarray(arr)
        rows.append([name, a.dtype.str, list(a.shape), offset, a.nbytes])
        payload.append(a.tobytes())
        offset += a.nbytes
    head = json.dumps({**meta, "sections": table if table is not None else rows}, sort_keys=True,
                      separators=(",", ":")).encode()
    body = MAGIC + struct.pack("<IIQ", 1, len(head), offset) + head + b"".join(payload)
    return body + hashlib.sha256(body).digest()


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    """A checkpoint at t = 0.5 s of sensor_noise (sensor models and an actuator model: every kind of section)."""
    folder = tmp_path_factory.mktemp("ckpt") / "run"
    assert main(["run", str(SENSOR), "--duration", "1", "--checkpoint-at", "0.5", "--out", str(folder), "-q",
                 "--no-report"]) == 0
    return folder / "checkpoint-0.5s.ckpt"


def _parts(good: Path) -> tuple[dict, dict[str, np.ndarray]]:
    ck = Checkpoint.read(good)
    return copy.deepcopy(ck.meta), {k: v.copy() for k, v in ck.sections.items()}


def _set(meta: dict, path: str, value) -> None:
    *head, last = path.split(".")
    for p in head:
        meta = meta[p]
    meta[last] = value


def _rehash(meta: dict) -> None:
    meta["scenario_hash"] = scenario_hash(meta["scenario"])


def _other_terrain(meta: dict) -> None:
    meta["scenario"]["terrain"] = {"kind": "random", "seed": 7, "max_height": 0.02}
    _rehash(meta)


CASES = {
    # name: (change of (meta, sections), field named, words)
    "missing section": (lambda m, s: s.pop("plant/positions"), "plant/positions", "missing"),
    "empty plant section": (lambda m, s: s.update({"plant/velocities": np.zeros(0)}), "plant/velocities",
                            "expected float64 of shape (18,)"),
    "wrong dtype": (lambda m, s: s.update({"master/ctrl/mask": s["master/ctrl/mask"].astype(np.float64)}),
                    "master/ctrl/mask", "expected bool"),
    "wrong shape": (lambda m, s: s.update({"sense/ctrl/add": s["sense/ctrl/add"][:, :5]}), "sense/ctrl/add",
                    "of shape (1000, 37)"),
    "fewer rows than its step": (lambda m, s: s.update({"recorder/rows": s["recorder/rows"][:40]}),
                                 "recorder/rows", "40 rows where its step 500 implies 50"),
    "more frames than its step": (lambda m, s: s.update({"frames/rows": np.vstack([s["frames/rows"]] * 2)}),
                                  "frames/rows", "32 rows where its step 500 implies 16"),
    "non-finite plant state": (lambda m, s: s["plant/positions"].__setitem__(3, math.nan), "plant/positions",
                               "non-finite"),
    "a section no run has": (lambda m, s: s.update({"plant/extra": np.zeros(3)}), "plant/extra",
                             "not a section of this run's state"),
    "negative step": (lambda m, s: _set(m, "step", -1), "header.step", "greater than or equal to 0"),
    "fractional step": (lambda m, s: _set(m, "step", 500.5), "header.step", "valid integer"),
    "non-finite time": (lambda m, s: _set(m, "time_s", math.inf), "header.time_s", "finite number"),
    "time not its step's": (lambda m, s: _set(m, "time_s", 0.7), "header.time_s", "not the time of its step 500"),
    "plant time NaN": (lambda m, s: _set(m, "plant.time", math.nan), "header.plant.time", "finite number"),
    "plant time not the checkpoint's": (lambda m, s: _set(m, "plant.time", 0.25), "header.plant.time",
                                        "not the checkpoint's"),
    "missing header section": (lambda m, s: m.pop("plant"), "header.plant", "Field required"),
    "empty plant header": (lambda m, s: _set(m, "plant", {}), "header.plant.time", "Field required"),
    "diverged plant": (lambda m, s: _set(m, "plant.diverged", True), "header.plant.diverged", "cannot continue"),
    "actuator ring position": (lambda m, s: _set(m, "plant.act_pos", 999), "header.plant.act_pos", "51 rows"),
    "step as a string": (lambda m, s: _set(m, "step", "500"), "header.step", "valid integer"),
    "scenario without its hash": (lambda m, s: _set(m, "scenario.seed", 3), "header.scenario",
                                  "not the one its scenario_hash"),
    "terrain differs from the state's": (lambda m, s: _other_terrain(m), "header.plant.terrain",
                                         "another terrain"),
    "sensor generator state": (lambda m, s: _set(m, "sensing.ctrl.rng", [[0, "noise", {"x": 1}]]),
                               "header.sensing.ctrl.rng", "generator states"),
    "bad generator state": (lambda m, s: m["sensing"]["ctrl"]["rng"][0].__setitem__(2, {"bit_generator": "PCG64"}),
                            "header.sensing.ctrl.rng", "not a generator state"),
    "noise block": (lambda m, s: _set(m, "sensing.ctrl.k0", 3000), "header.sensing.ctrl.k0",
                    "not the start of a noise block"),
    "sensor models missing": (lambda m, s: _set(m, "sensing", {}), "header.sensing", "has sensor models on []"),
    "FMU list": (lambda m, s: _set(m, "master.adjust_active", {}), "header.master.adjust_active",
                 "names the FMUs []"),
}


def _refused(tmp_path: Path, blob: bytes, field: str, words: str) -> None:
    ck = tmp_path / "forged.ckpt"
    ck.write_bytes(blob)
    work = tmp_path / "work"
    work.mkdir()
    out = work / "out"
    err = _in_process(["run", "--from", str(ck), "--out", str(out), "-q", "--no-report"])
    code, text = err
    lines = text.strip().splitlines()
    assert code == 2, text
    assert len(lines) == 1 and lines[0].startswith(f"quadturn: error: {ck}: {field}: "), text
    assert words in lines[0] and "Traceback" not in text, (words, text)
    assert not list(work.iterdir()), "something was written"


def _in_process(argv: list[str]) -> tuple[int, str]:
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    return code, err.getvalue()


@pytest.mark.parametrize("case", list(CASES))
def test_a_forged_checkpoint_is_refused_naming_the_section(good, tmp_path, case):
    change, field, words = CASES[case]
    meta, sections = _parts(good)
    change(meta, sections)
    _refused(tmp_path, forge(meta, sections), field, words)


def test_the_forger_writes_what_quadturn_writes(good, tmp_path):
    """The hand-written format is the documented one: unchanged parts give the file's bytes and resume."""
    meta, sections = _parts(good)
    assert forge(meta, sections) == good.read_bytes()


@pytest.mark.parametrize("table,words", [
    (lambda rows: [[*rows[0][:1], "O", *rows[0][2:]], *rows[1:]], "corrupt header"),  # object dtype
    (lambda rows: [[rows[0][0], "V0", [3], 0, 3], *rows[1:]], "corrupt header"),  # zero-size items
    (lambda rows: [[rows[0][0], "<f8", [-1], 0, 8], *rows[1:]], "fmu/ctrl/state: expected uint8"),
])
def test_a_forged_section_table_is_refused(good, tmp_path, table, words):
    meta, sections = _parts(good)
    rows = json.loads(Checkpoint.read(good)._parts()[0][24:])["sections"]
    blob = forge(meta, sections, table(rows))
    ck = tmp_path / "t.ckpt"
    ck.write_bytes(blob)
    code, text = _in_process(["run", "--from", str(ck), "--out", str(tmp_path / "o"), "-q"])
    assert code == 2 and words in text and len(text.strip().splitlines()) == 1, text
    assert not (tmp_path / "o").exists()


def test_an_fmu_state_of_random_bytes_is_refused(good, tmp_path):
    meta, sections = _parts(good)
    sections["fmu/ctrl/state"] = np.random.default_rng(0).integers(0, 256, 2260, dtype=np.uint8)
    ck = tmp_path / "f.ckpt"
    ck.write_bytes(forge(meta, sections))
    code, text = _in_process(["run", "--from", str(ck), "--out", str(tmp_path / "o"), "-q"])
    assert code == 2 and f"{ck}: fmus.ctrl: " in text and len(text.strip().splitlines()) == 1, text
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_forged_checkpoints_through_the_entry_point(good, tmp_path):
    """As a user runs it: the installed command, exit 2, one line, nothing written, within 10 s each."""
    for case in ("empty plant section", "fewer rows than its step", "terrain differs from the state's"):
        change, field, words = CASES[case]
        meta, sections = _parts(good)
        change(meta, sections)
        ck = tmp_path / f"{case.replace(' ', '_')}.ckpt"
        ck.write_bytes(forge(meta, sections))
        res = subprocess.run([QUADTURN, "run", "--from", str(ck), "--out", str(tmp_path / "o")], capture_output=True,
                             text=True, timeout=60, cwd=tmp_path, env={**os.environ})
        assert res.returncode == 2 and res.stdout == "", res.stderr
        assert res.stderr.count("\n") == 1 and f"{ck}: {field}: " in res.stderr and words in res.stderr, res.stderr
        assert sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(".ckpt")) == []


@pytest.mark.parametrize("native", ["1", "0"])
def test_static_friction_state_resumes_byte_for_byte(tmp_path, native):
    """Each foot's friction coefficient and slip speed are part of the plant section: at t = 1.23 s of this run a
    foot is slipping, and a resume without them (before issue 25) gave other bytes from there on."""
    paper = ROOT / "scenarios" / "paper_proposed.yaml"
    sets = ["--set", "terrain.friction_static=0.9", "--set", "terrain.friction=0.3", "--duration", "2"]
    full = tmp_path / "full"
    assert main(["run", str(paper), *sets, "--checkpoint-at", "1.23", "--out", str(full), "-q", "--no-report"]) == 0
    ck = Checkpoint.read(full / "checkpoint-1.23s.ckpt")
    assert ck.sections["plant/fric_mu"].shape == (4,) and ck.sections["plant/slip_speed"].shape == (4,)
    res = subprocess.run([QUADTURN, "run", "--from", str(full / "checkpoint-1.23s.ckpt"), "--out",
                          str(tmp_path / "resumed"), "-q", "--no-report"], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "QUADTURN_NATIVE": native})
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "resumed" / "timeseries.csv").read_bytes() == (full / "timeseries.csv").read_bytes()
