"""Property: whatever a scenario file says, ``quadturn run`` exits 0 (it ran) or 2 (one line: bad input), never 1,
never prints a traceback and never leaves a temporary folder behind; whatever a sweep file says, ``quadturn sweep
--list`` exits 0 or 2 the same way.

The files are mutations of one small scenario at every level: keys removed, renamed or given twice, values
replaced by wrong types, NaN, infinities, huge, negative or tiny numbers, empty lists and deep structures. YAML-level
mutations add anchors and aliases (also recursive ones and alias bombs), merge keys ``<<``, tags (``!!python/object``,
``!!binary``, ``!!set``...) and huge scalars; ``--set`` mutations give the command line odd keys (deep, long, bad
indices) and values. Most fail validation in milliseconds; the few that validate run for at most 0.05 s (a valid
``duration`` is cut to it).
Examples are derandomized: every run of the suite tries the same ones. ``QUADTURN_FUZZ_EXAMPLES=N`` sets how many,
``QUADTURN_FUZZ_RANDOM=1`` draws new ones each time (to explore).
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from quadturn.cli import main

QUADTURN = str(Path(sys.executable).parent / "quadturn")
FLAT = Path(__file__).resolve().parents[1] / "scenarios" / "flat_turn.yaml"
DURATION = 0.05
EXAMPLES = int(os.environ.get("QUADTURN_FUZZ_EXAMPLES", "400"))
YAML_EXAMPLES = max(1, EXAMPLES // 3)
"""Examples of each of the YAML-level and ``--set`` fuzzes (about 10 s each at the default)."""
FIXED = not os.environ.get("QUADTURN_FUZZ_RANDOM")


class Map(list):
    """A YAML mapping as a list of [key, value] pairs, so that a key can be given twice."""


class Raw(str):
    """YAML text written as it is (a tag, an alias, a merge key, an alias bomb)."""


class Anchor:
    """A value written with an anchor ``&name`` in front."""

    def __init__(self, name: str, value: Any):
        self.name, self.value = name, value


def _tree(v: Any) -> Any:
    if isinstance(v, dict):
        return Map([[k, _tree(x)] for k, x in v.items()])
    if isinstance(v, list):
        return [_tree(x) for x in v]
    return v


BASE = _tree({
    "base": "_b.yaml",
    "duration": DURATION,
    "seed": 1,
    "robot": {"detector": "dart", "yaw0": 0.1, "fall_height": 0.15, "fall_angle": 0.8},
    "terrain": {"kind": "random", "seed": 3, "max_height": 0.02, "density": 1.0, "extent": 2.0},
    "steps": {"communication": 0.001, "plant": 0.001},
    "fmus": {"ctrl": {"parameters": {"mode": 2, "radius": 1.5, "turn_dir": 1, "kp": [300.0, 300.0, 300.0]}}},
    "auto_connect": True,
    "connections": ["plant.rpy -> ctrl.rpy", "ctrl.tau -> plant.tau"],
    "outputs": {"interval": 0.01, "signals": ["plant.pos", "ctrl.K_imp"]},
    "events": [{"time": 0.02, "target": "ctrl.radius", "action": "set", "value": 2.0},
               {"time": 0.03, "target": "plant", "action": "push", "force": [0.0, 30.0, 0.0], "duration": 0.01}],
})


SWEEP = _tree({
    "description": "fuzz",
    "scenario": str(FLAT),
    "set": {"duration": DURATION, "outputs.interval": 0.01},
    "grid": {"fmus.ctrl.parameters.mode": [0, 2], "terrain": [{"kind": "flat"}, {"kind": "random", "seed": 2}]},
    "random": {"n": 2, "seed": 1, "parameters": {"fmus.ctrl.parameters.imp_K": {"uniform": [5000, 12000]},
                                                  "fmus.ctrl.parameters.comp_enable": {"choice": [0, 1]}}},
    "seeds": {"start": 0, "count": 2},
    "seed_path": "seed",
    "limit": 10,
})


def _deep(n: int, mapping: bool) -> Any:
    v: Any = 1
    for _ in range(n):
        v = Map([["a", v]]) if mapping else [v]
    return v


BAD_VALUES = st.one_of(
    st.sampled_from([None, True, False, "", "x", "plant", "ctrl.radius", "1.5", 0, 1, -1, 2, 7, 0.5, -0.5, 1e-300,
                     1e300, -1e300, 10**20, 2**63, -(2**63), 10**400, math.nan, math.inf, -math.inf, [], Map(),
                     [1, 2, 3], ["a"], [math.nan], [1e300] * 3, Map([["a", 1]]), _deep(8, False), _deep(30, False),
                     _deep(30, True)]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.text(max_size=6),
)
NEW_KEYS = st.one_of(st.sampled_from(["base", "duration", "x", "", "1", "kind", "time", "ctrl", "plant", 1, 1.5, None,
                                      True]),
                     st.text(min_size=1, max_size=6))


def _slots(node: Any, out: list) -> list:
    """Every (container, index) below ``node``, containers first."""
    if isinstance(node, Map):
        for i, (_, v) in enumerate(node):
            out.append((node, i))
            _slots(v, out)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append((node, i))
            _slots(v, out)
    return out


def _mutate(data, tree: Map) -> None:
    slots = _slots(tree, [])
    parent, i = slots[data.draw(st.integers(0, len(slots) - 1), label="slot")]
    is_map = isinstance(parent, Map)
    ops = ["remove", "replace", "append"] + (["rename", "duplicate"] if is_map else [])
    op = data.draw(st.sampled_from(ops), label="op")
    value = _copy(data.draw(BAD_VALUES, label="value")) if op in ("replace", "append", "duplicate") else None
    if op == "remove":
        del parent[i]
    elif op == "replace":
        if is_map:
            parent[i][1] = value
        else:
            parent[i] = value
    elif op == "append":
        parent.append([data.draw(NEW_KEYS, label="key"), value] if is_map else value)
    elif op == "rename":
        parent[i][0] = data.draw(NEW_KEYS, label="key")
    else:
        parent.append([parent[i][0], data.draw(st.sampled_from([parent[i][1], value]), label="twin")])


def _yaml(v: Any) -> str:
    """Flow-style YAML, keeping duplicate keys."""
    if isinstance(v, Raw):
        return str(v)
    if isinstance(v, Anchor):
        return f"&{v.name} {_yaml(v.value)}"
    if isinstance(v, Map):
        return "{" + ", ".join(f"{_yaml(k)}: {_yaml(x)}" for k, x in v) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(_yaml(x) for x in v) + "]"
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return ".nan"
        if math.isinf(v):
            return ".inf" if v > 0 else "-.inf"
        mantissa, e, exp = repr(v).partition("e")
        return mantissa + ("" if "." in mantissa else ".0") + e + exp  # PyYAML's floats need a dot
    if isinstance(v, int):
        return str(v)
    return json.dumps(v, ensure_ascii=False)


def _cap_duration(tree: Map) -> None:
    for pair in tree:
        v = pair[1]
        if pair[0] == "duration" and isinstance(v, int | float) and not isinstance(v, bool) and v > DURATION:
            pair[1] = DURATION


def _check(code: int, err: str, folder: Path, path: Path, systmp: Path, ran: bool = True) -> None:
    assert code in (0, 2), err
    assert "Traceback" not in err, err
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("quadturn: error: ") and str(path) in lines[0], err
    expected = {"s.yaml", "_b.yaml"} | ({"out"} if code == 0 and ran else set())
    assert {p.name for p in folder.iterdir()} == expected, "left behind"
    if code == 0 and ran:
        assert (folder / "out" / "summary.json").is_file()
    assert not list(systmp.iterdir()), f"temporary files left: {list(systmp.iterdir())}"


@pytest.fixture
def systmp(tmp_path, monkeypatch) -> Path:
    """A private system temporary folder, to see what a run leaves in it."""
    folder = tmp_path / "systmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def _copy(v: Any) -> Any:
    if isinstance(v, Anchor):
        return Anchor(v.name, _copy(v.value))
    if isinstance(v, Map):
        return Map([[k, _copy(x)] for k, x in v])
    if isinstance(v, list):
        return [_copy(x) for x in v]
    return v


def _bomb(levels: int) -> Raw:
    """A flow sequence whose anchors nest ``levels`` deep, each holding ten aliases of the one before."""
    parts = ["&z0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"] + [f"&z{i} [" + ", ".join([f"*z{i - 1}"] * 10) + "]"
                                                      for i in range(1, levels)]
    return Raw("[" + ", ".join(parts) + "]")


TAGGED = st.sampled_from([Raw(t) for t in (
    '!!python/object:os.system ["true"]', '!!python/object/apply:os.system ["true"]', "!!python/name:os.system ''",
    "!!python/tuple [1, 2]", "!!binary aGVsbG8=", "!!set {a, b}", "!!timestamp 2001-12-14", '!!float "nan"',
    '!!int "12"', "!!str 5", "!!omap [{a: 1}]", "!!pairs [{a: 1}, {a: 2}]", '!!null ""', "!custom 1", "!!map {a: 1}",
    "!!seq [1]", '!!bool "yes"', "!!float 1e400", "!<tag:yaml.org,2002:int> 3", "!!merge <<")])
HUGE = st.sampled_from([Raw('"' + "x" * 200_000 + '"'), Raw("1" * 5000), Raw("-" + "9" * 4301),
                        Raw("1" + "0" * 400 + ".5"), Raw("0x" + "f" * 3000), Raw("1_000" * 2000), _bomb(6), _bomb(8),
                        Raw("[" * 60 + "]" * 60)])


def _yaml_mutate(data, tree: Map) -> None:
    """One YAML-level change: an anchor and an alias to it (anywhere after it, or inside it: recursive), a merge
    key, a tag or a huge scalar."""
    slots = _slots(tree, [])
    op = data.draw(st.sampled_from(["alias", "merge", "tag", "huge"]), label="yaml op")
    parent, i = slots[data.draw(st.integers(0, len(slots) - 1), label="slot")]
    if op == "alias":
        j = data.draw(st.integers(0, len(slots) - 1), label="alias slot")
        name = f"a{data.draw(st.integers(0, 3), label='anchor')}"
        target, k = slots[j]
        old = parent[i][1] if isinstance(parent, Map) else parent[i]
        anchored = Anchor(name, old)
        if isinstance(parent, Map):
            parent[i][1] = anchored
        else:
            parent[i] = anchored
        if j != i:
            if isinstance(target, Map):
                target[k][1] = Raw(f"*{name}")
            else:
                target[k] = Raw(f"*{name}")
        return
    if op == "merge":
        maps = [(p, n) for p, n in slots if isinstance(p, Map)]
        parent, i = maps[data.draw(st.integers(0, len(maps) - 1), label="map")] if maps else (tree, 0)
        source = data.draw(st.sampled_from([Raw("*a0"), Map([["duration", 0.01]]), [Map([["seed", 2]]), Raw("*a0")],
                                            1, Raw("[*a0, *a0]")]), label="merge value")
        if data.draw(st.booleans(), label="anchor first") and parent:
            parent[0][1] = Anchor("a0", parent[0][1])
        parent.append([Raw("<<"), source])
        return
    value = data.draw(TAGGED if op == "tag" else HUGE, label=op)
    if isinstance(parent, Map) and data.draw(st.booleans(), label="as key"):
        parent.append([value, 1])
    elif isinstance(parent, Map):
        parent[i][1] = value
    else:
        parent[i] = value


def _dotted(tree: Map) -> list[str]:
    """Every field path of ``tree`` as --set writes it (``fmus.ctrl.parameters.kp[2]``)."""
    out: list[str] = []

    def walk(node: Any, path: str) -> None:
        if isinstance(node, Map):
            for k, v in node:
                out.append(f"{path}.{k}" if path else str(k))
                walk(v, out[-1])
        elif isinstance(node, list):
            for j, v in enumerate(node):
                out.append(f"{path}[{j}]")
                walk(v, out[-1])

    walk(tree, "")
    return out


SET_KEYS = st.one_of(st.sampled_from(_dotted(BASE)), st.sampled_from(
    ["", "=", ".", "a..b", "events[", "events[x]", "events[-1].time", "events[99].time", "events.0.time", "[0]",
     "fmus.ctrl.parameters.radius.x", "duration.x", ".".join(["a"] * 60_000), "x" * 5000, "events" + "[0]" * 30,
     ".".join(["fmus"] * 25), "robot.q0[11]", "connections[0]", "fmus.new.path", "terrain.kind"]),
    st.text(min_size=1, max_size=12))


def _set_value(data) -> str:
    kind = data.draw(st.sampled_from(["value", "tag", "huge", "text"]), label="set value")
    if kind == "value":
        return _yaml(_copy(data.draw(BAD_VALUES, label="value")))
    if kind == "text":
        return data.draw(st.text(max_size=10), label="text")
    return str(data.draw(TAGGED if kind == "tag" else HUGE, label=kind))


_counters: dict[str, itertools.count] = {}
"""Example numbers per test folder (hypothesis reuses one ``tmp_path`` for all examples of a test)."""


def _example(data, root: Path, base: Map = BASE, yaml_level: bool = False, fewest: int = 1) -> tuple[Path, Path]:
    """Draw a mutation of ``base`` (with ``yaml_level``, one of :func:`_yaml_mutate` first; ``fewest`` other
    mutations at least, up to 3) and write it into a new folder of ``root``: (folder, file)."""
    tree = _copy(base)
    _cap_duration(tree)
    if yaml_level:
        _yaml_mutate(data, tree)
    for _ in range(data.draw(st.integers(fewest, max(fewest, 3)), label="mutations")):
        if _slots(tree, []):
            _mutate(data, tree)
    _cap_duration(tree)
    folder = root / f"ex{next(_counters.setdefault(str(root), itertools.count()))}"
    folder.mkdir()
    (folder / "_b.yaml").write_text("description: the base\n")
    path = folder / "s.yaml"
    path.write_text(_yaml(tree) + "\n")
    return folder, path


@settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=FIXED,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@pytest.mark.slow
@given(data=st.data())
def test_mutated_scenarios_exit_0_or_2_in_process(data, tmp_path, systmp):
    folder, path = _example(data, tmp_path)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", str(path), "--out", str(folder / "out"), "--no-report", "-q"])
    event(f"exit {code}")
    _check(code, err.getvalue(), folder, path, systmp)


@settings(max_examples=4, deadline=None, database=None, derandomize=FIXED,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@pytest.mark.slow
@given(data=st.data())
def test_mutated_scenarios_through_the_entry_point(data, tmp_path):
    folder, path = _example(data, tmp_path)
    systmp = folder.parent / f"{folder.name}-tmp"
    systmp.mkdir()
    res = subprocess.run([QUADTURN, "run", str(path), "--out", str(folder / "out"), "--no-report", "-q"],
                         capture_output=True, text=True, timeout=300, env={**os.environ, "TMPDIR": str(systmp)})
    _check(res.returncode, res.stderr, folder, path, systmp)


@settings(max_examples=EXAMPLES // 2, deadline=None, database=None, derandomize=FIXED,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@pytest.mark.slow
@given(data=st.data())
def test_mutated_sweeps_exit_0_or_2(data, tmp_path, systmp):
    folder, path = _example(data, tmp_path, SWEEP)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main(["sweep", str(path), "--list"])
    event(f"exit {code}")
    _check(code, err.getvalue(), folder, path, systmp, ran=False)
    assert code == 2 or all("quadturn run" in line for line in out.getvalue().splitlines())



@settings(max_examples=YAML_EXAMPLES, deadline=None, database=None, derandomize=FIXED,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@pytest.mark.slow
@given(data=st.data())
def test_yaml_level_mutations_exit_0_or_2(data, tmp_path, systmp):
    folder, path = _example(data, tmp_path, yaml_level=True, fewest=0)
    err = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", str(path), "--out", str(folder / "out"), "--no-report", "-q"])
    event(f"exit {code}")
    _check(code, err.getvalue(), folder, path, systmp)
    assert code == 0 or time.perf_counter() - t0 < 5, "a refusal took seconds"


@settings(max_examples=YAML_EXAMPLES, deadline=None, database=None, derandomize=FIXED,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@pytest.mark.slow
@given(data=st.data())
def test_set_mutations_exit_0_or_2(data, tmp_path, systmp):
    folder, path = _example(data, tmp_path, fewest=data.draw(st.sampled_from([0, 0, 1]), label="file mutations"))
    sets = [f"{data.draw(SET_KEYS, label='key')}={_set_value(data)}"
            for _ in range(data.draw(st.integers(1, 3), label="sets"))]
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", str(path), *(a for kv in sets for a in ("--set", kv)), "--set", f"duration={DURATION}",
                     "--out", str(folder / "out"), "--no-report", "-q"])
    event(f"exit {code}")
    _check(code, err.getvalue(), folder, path, systmp)
