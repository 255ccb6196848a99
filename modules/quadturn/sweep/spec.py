"""Sweep files: the YAML schema (pydantic, unknown keys rejected) and its expansion into runs.

A sweep file is one mapping::

    description: "..."
    scenario: ../flat_turn.yaml          # base scenario, relative to this file (required)
    set:                                 # fixed overrides, dotted paths as in `quadturn run --set`
      duration: 20
      terrain: {kind: random, extent: 3.5}
    grid:                                # cartesian product of the listed values
      fmus.ctrl.parameters.mode: [0, 1, 2]
      terrain.max_height: [0.02, 0.03]
    random:                              # n seeded draws, each a value per path
      n: 10
      seed: 0
      parameters:
        fmus.ctrl.parameters.imp_K: {uniform: [5000, 12000]}
        fmus.ctrl.parameters.geo_gain: {loguniform: [0.5, 5]}
        fmus.ctrl.parameters.comp_enable: {choice: [0, 1]}
    seeds: {start: 0, count: 200}        # or a list [0, 1, 5]; each value is set at seed_path
    seed_path: terrain.seed              # default
    limit: null                          # keep only the first N runs
    needs:                               # generated files the runs use (relative to this file) -> what writes them
      ../../reports/robots/longleg.urdf: python scripts/heldout_robots.py reports/robots

``from: CHECKPOINT`` (a ``.ckpt`` file, relative to this file) instead of ``scenario`` starts every run from that
checkpoint: the overrides are then those ``quadturn run --from`` takes (tunable parameters, events after the
checkpoint, the duration), refused up front otherwise, and each run's command is ``quadturn run --from ...``.
``from: {scenario: ../flat_turn.yaml, at: 20, set: {duration: 21}}`` makes that checkpoint first (a run of the
scenario up to ``at``, once: cached per user by everything that decides its bytes).

Runs are ordered seed-major (for each seed, for each draw, for each grid point, the last grid path varying
fastest), so a ``limit`` keeps whole grid blocks of the first seeds. Uniform draws are rounded to 6 significant
digits so that the rerun command states them exactly. Every run is the base scenario with its overrides, in the
order fixed, grid, random, seed; its id is a hash of the base file name and those overrides.

Everything is checked before a run starts: the files of ``needs`` (a missing one is an error naming the command
that writes it), the run count (from the sizes, before expanding; at most
:data:`MAX_RUNS` after ``limit``), and every value a run can get, each against the base scenario with the fixed
overrides: every grid value, every ``choice``, both ends of a ``uniform``/``loguniform`` range, the first and last
seed. Errors are :class:`~quadturn.scenario.ScenarioError` naming the sweep file and the field (the CLI exits 2).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, field_validator, model_validator

import quadturn
from quadturn.scenario import (
    ScenarioError,
    _pydantic_error,
    apply_override,
    from_dict,
    load,
    load_yaml_file,
    read_yaml,
)

DIGITS = 6
"""Significant digits kept of a uniform draw."""
MAX_RUNS = 100_000
"""Most runs a sweep may plan (after ``limit``)."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False,
                              use_attribute_docstrings=quadturn.FIELD_DOCSTRINGS)


class FromScenario(_Strict):
    """``from:`` a checkpoint made from ``scenario`` (relative to the sweep file) with ``set`` at time ``at``."""

    scenario: str
    """The scenario the checkpoint is made from (relative to the sweep file)."""
    at: float = Field(ge=0)
    """Simulated time of the checkpoint (s)."""
    set: dict[str, Any] = Field(default_factory=dict)
    """Overrides of that scenario (dotted paths as ``--set``)."""


class Distribution(_Strict):
    """Exactly one of ``uniform: [lo, hi]``, ``loguniform: [lo, hi]`` (lo > 0) or ``choice: [values...]``."""

    model_config = ConfigDict(json_schema_extra={"oneOf": [{"required": [k]} for k in ("uniform", "loguniform",
                                                                                       "choice")]})

    uniform: list[float] | None = Field(default=None, min_length=2, max_length=2)
    """[lo, hi]: uniform draws, rounded to 6 significant digits."""
    loguniform: list[float] | None = Field(default=None, min_length=2, max_length=2)
    """[lo, hi] with lo > 0: draws uniform in log, rounded to 6 significant digits."""
    choice: list[Any] | None = Field(default=None, min_length=1)
    """Values drawn with equal probability."""

    @model_validator(mode="after")
    def _one(self) -> Distribution:
        given = [k for k in ("uniform", "loguniform", "choice") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of uniform: [lo, hi], loguniform: [lo, hi], choice: [values]")
        for key in ("uniform", "loguniform"):
            lims = getattr(self, key)
            if lims is not None:
                lo, hi = lims
                if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                    raise ValueError(f"{key}: needs finite [lo, hi] with lo <= hi, got {lims}")
                if key == "loguniform" and lo <= 0:
                    raise ValueError(f"loguniform: needs lo > 0, got {lims}")
        return self

    def extremes(self) -> list[Any]:
        """The values to check up front: every choice, or both ends of the range (as given and as rounded)."""
        if self.choice is not None:
            return list(self.choice)
        lims = self.uniform if self.uniform is not None else self.loguniform
        return list(dict.fromkeys([*lims, *(float(f"{x:.{DIGITS}g}") for x in lims)]))

    def draw(self, rng) -> Any:
        if self.choice is not None:
            return self.choice[int(rng.integers(len(self.choice)))]
        if self.uniform is not None:
            x = rng.uniform(*self.uniform)
        else:
            lo, hi = self.loguniform
            x = math.exp(rng.uniform(math.log(lo), math.log(hi)))
        return float(f"{x:.{DIGITS}g}")


class Random(_Strict):
    """``n`` draws from a generator seeded with ``seed``; each draw samples every path in file order."""

    n: int = Field(ge=1, le=1_000_000)
    """Number of draws."""
    seed: int = Field(default=0, ge=0)
    """Seed of the draws' generator."""
    parameters: dict[str, Distribution] = Field(min_length=1)
    """Dotted path -> its distribution."""


class SeedRange(_Strict):
    """Seeds ``start, start + 1, ..., start + count - 1``."""

    start: int = Field(default=0, ge=0)
    """First seed."""
    count: int = Field(ge=1, le=1_000_000)
    """Number of seeds."""


_SEED_LIST = TypeAdapter(list[int], config=ConfigDict(strict=True))


class SweepFile(_Strict):
    """The sweep file's fields (see the module docstring)."""

    description: str = ""
    """One line shown by ``quadturn list`` and in the report."""
    scenario: str | None = None
    """The base scenario (relative to this file, or a shipped scenario's name)."""
    from_: str | FromScenario | None = Field(default=None, alias="from")
    """Instead of ``scenario``: a checkpoint file, or the checkpoint to make first."""
    set: dict[str, Any] = Field(default_factory=dict)
    """Fixed overrides of every run (dotted paths as ``quadturn run --set``)."""
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    """Dotted path -> values: the cartesian product of the lists."""
    random: Random | None = None
    """Seeded random draws of parameters."""
    seeds: list[int] | SeedRange | None = None
    """Seeds set at ``seed_path`` (a list or ``{start, count}``); each multiplies the runs."""
    seed_path: str = "terrain.seed"
    """Where each seed goes."""
    limit: int | None = Field(default=None, ge=1)
    """Keep only the first N runs (seed-major order)."""
    needs: dict[str, str] = Field(default_factory=dict)
    """Generated files the runs use (relative to this file; e.g. URDFs a script writes) -> the command that writes
    them, named by the error when one is missing."""

    @field_validator("grid")
    @classmethod
    def _nonempty(cls, v: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for key, values in v.items():
            if not values:
                raise ValueError(f"grid path {key!r} needs at least one value")
        return v

    @field_validator("seeds", mode="wrap")
    @classmethod
    def _seeds(cls, v, handler):
        """A list validates as seeds, a mapping as a :class:`SeedRange` (an error names the one meant)."""
        if v is None:
            return v
        if isinstance(v, dict):
            return SeedRange.model_validate(v)
        if not isinstance(v, list):
            raise ValueError(f"expected a list of seeds or {{start: S, count: N}}, got {v!r}")
        v = _SEED_LIST.validate_python(v)
        if not v:
            raise ValueError("needs at least one seed")
        if any(s < 0 for s in v):
            raise ValueError("seeds must be >= 0")
        if len(set(v)) != len(v):
            raise ValueError("seeds must be distinct")
        return v

    def seed_values(self) -> list[int]:
        if self.seeds is None:
            return []
        if isinstance(self.seeds, SeedRange):
            return list(range(self.seeds.start, self.seeds.start + self.seeds.count))
        return list(self.seeds)


def _same(a: Any, b: Any) -> bool:
    """Equal, with NaN equal to NaN (so that a NaN reaches the scenario's own check)."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return a == b


def format_value(v: Any) -> str:
    """``v`` as the YAML text ``--set`` parses back to the same value (flow style for lists and mappings)."""
    text = yaml.safe_dump(v, default_flow_style=True, width=math.inf, sort_keys=False).strip()
    if text.endswith("\n..."):
        text = text[: -len("\n...")].strip()
    elif text.endswith("..."):
        text = text[:-3].strip()
    if not _same(yaml.safe_load(text), v):
        raise ValueError(f"value {v!r} does not round-trip through YAML")
    return text


@dataclass(frozen=True)
class Run:
    """One planned run: its position, id, the varied values, the full override list and the rerun command."""

    index: int
    id: str
    values: dict[str, Any]
    seed: int | None
    overrides: tuple[str, ...]
    command: str


@dataclass
class Sweep:
    """A loaded sweep: the file, its base scenario (absolute path) and the expanded runs."""

    file: Path
    spec: SweepFile
    scenario: Path
    fixed: list[str]
    runs: list[Run] = field(default_factory=list)
    total: int = 0
    """Runs before ``limit``."""
    base_hash: str = ""
    """Hash of the base scenario's merged content: a resumed sweep warns when it changed."""
    checkpoint: Any = None
    """The :class:`~quadturn.master.checkpoint.Checkpoint` every run starts from (``from:``; then ``scenario`` is
    its file), else None."""

    @property
    def name(self) -> str:
        return self.file.stem

    @property
    def base_name(self) -> str:
        """The name of the runs' scenario (the checkpoint's scenario for ``from:``)."""
        return self.checkpoint.meta["name"] if self.checkpoint is not None else self.scenario.stem

    def raw(self) -> dict[str, Any]:
        """The base scenario's raw mapping (base chain merged; the checkpoint's resolved scenario for ``from:``)."""
        return copy.deepcopy(self.checkpoint.meta["scenario"]) if self.checkpoint is not None else \
            read_yaml(self.scenario)

    def validate(self, data: dict[str, Any]):
        """``data`` as the run's checked scenario (a fork of the checkpoint for ``from:``); ScenarioError."""
        sc = from_dict(data, self.scenario, self.base_name)
        if self.checkpoint is not None:
            from quadturn.master.checkpoint import check_fork_files

            check_fork_files(self.checkpoint, sc)
        return sc

    @property
    def axes(self) -> list[str]:
        """The varied paths (grid, then random), without the seed path."""
        keys = list(self.spec.grid)
        if self.spec.random is not None:
            keys += [k for k in self.spec.random.parameters if k not in keys]
        return keys


def _display_path(p: Path) -> str:
    try:
        rel = os.path.relpath(p, Path.cwd())
    except ValueError:
        return str(p)
    return rel if not rel.startswith("..") else str(p)


def command(scenario: Path, overrides: list[str] | tuple[str, ...], checkpoint: bool = False) -> str:
    """The shell command that reruns one run alone (``checkpoint``: ``scenario`` is a checkpoint to start from)."""
    parts = ["quadturn", "run", *(["--from"] if checkpoint else []), _display_path(scenario)]
    for o in overrides:
        parts += ["--set", o]
    return shlex.join(parts)


def run_id(scenario_name: str, overrides: list[str] | tuple[str, ...]) -> str:
    """12 hex digits of the SHA-1 of the base scenario's file name and the overrides in order."""
    return hashlib.sha1("\n".join([scenario_name, *overrides]).encode()).hexdigest()[:12]


def _assign(key: str, value: Any, file: Path, fld: str) -> str:
    try:
        return f"{key}={format_value(value)}"
    except ValueError as e:
        raise ScenarioError(file, fld, str(e)) from None


def _check_values(raw: dict[str, Any], sweep: Sweep, key: str, values: list[Any], file: Path, fld: str) -> None:
    """Reject a path that cannot be applied, or a value the base scenario (with the fixed overrides, ``raw``)
    refuses; the error names the sweep field, the value and what the scenario said."""
    base = sweep.scenario
    for value in values:
        data = copy.deepcopy(raw)
        assignment = _assign(key, value, file, fld)
        try:
            apply_override(data, assignment)
        except ValueError as e:
            raise ScenarioError(file, fld, str(e).removeprefix("--set ")) from None
        try:
            sweep.validate(data)
        except ScenarioError as e:
            under = key == e.field or key.startswith((e.field + ".", e.field + "["))
            what = e.message if under else f"{e.field}: {e.message}" if e.field else e.message
            head = "" if under and "unknown" in e.message else f"value {format_value(value)}: "
            raise ScenarioError(file, fld, f"{head}{what} (in the scenario {base.name})") from None


def _count(spec: SweepFile, limit: int | None, file: Path) -> int:
    """The number of runs the sweep expands to, from the sizes alone; refuses more than :data:`MAX_RUNS`."""
    sizes = {f"grid.{k}": len(v) for k, v in spec.grid.items()}
    if spec.random is not None:
        sizes["random.n"] = spec.random.n
    if spec.seeds is not None:
        sizes["seeds"] = spec.seeds.count if isinstance(spec.seeds, SeedRange) else len(spec.seeds)
    total = math.prod(sizes.values())
    planned = total if limit is None else min(total, limit)
    if planned > MAX_RUNS:
        fld = max(sizes, key=sizes.get)
        raise ScenarioError(file, fld, f"the sweep expands to {total} runs ({' x '.join(map(str, sizes.values()))} "
                            f"for {', '.join(sizes)}), over the {MAX_RUNS} limit: use fewer values or limit: N")
    return total


def load_sweep(path: str | Path, extra_sets: list[str] | tuple[str, ...] = (), limit: int | None = None) -> Sweep:
    """Read and validate a sweep file, check the base scenario with the fixed overrides (plus ``extra_sets``,
    e.g. from the command line), and expand the runs. Raises :class:`ScenarioError`."""
    import numpy as np

    path = Path(path)
    data = load_yaml_file(path, missing="sweep file not found")
    if not isinstance(data, dict):
        raise ScenarioError(path, "", "expected a mapping with at least 'scenario'")
    try:
        spec = SweepFile.model_validate(data)
    except ValidationError as e:
        raise _pydantic_error(path, e) from None
    limit = limit if limit is not None else spec.limit
    for need, maker in spec.needs.items():
        if not (path.parent / need).is_file():
            raise ScenarioError(path, f"needs.{need}", f"file not found ({(path.parent / need).resolve()}): it is "
                                f"generated, run `{maker}` first")
    if (spec.scenario is None) == (spec.from_ is None):
        raise ScenarioError(path, "scenario" if spec.scenario is None else "from",
                            "required field is missing (or from: CHECKPOINT)" if spec.scenario is None else
                            "give scenario or from (a checkpoint), not both")
    total = _count(spec, limit, path)

    ck = None
    if spec.from_ is not None:
        from quadturn.master.checkpoint import Checkpoint, cached

        try:
            if isinstance(spec.from_, FromScenario):
                src = (path.parent / spec.from_.scenario).resolve()
                if not src.is_file():
                    raise ScenarioError(path, "from.scenario", f"scenario {spec.from_.scenario} not found next to "
                                        "the sweep file")
                sets = [_assign(k, v, path, f"from.set.{k}") for k, v in spec.from_.set.items()]
                base = cached(src, spec.from_.at, sets)
            else:
                base = (path.parent / spec.from_).resolve()
            ck = Checkpoint.read(base)
        except ScenarioError as e:
            fld = e.field if e.field.startswith("from") else "from"
            raise ScenarioError(path, fld, e.message) from None
    else:
        base = (path.parent / spec.scenario).resolve()
        if not base.is_file():
            raise ScenarioError(path, "scenario", f"base scenario {spec.scenario} not found next to the sweep file")
    sweep = Sweep(path, spec, base, [], checkpoint=ck)
    fixed = [_assign(k, v, path, f"set.{k}") for k, v in spec.set.items()]
    for i, s in enumerate(extra_sets):
        key, sep, _ = s.partition("=")
        if not sep or not key.strip():
            raise ScenarioError(path, f"--set[{i}]", f"expected key=value, got {s!r}")
        fixed.append(s.strip())
    varied = list(spec.grid) + (list(spec.random.parameters) if spec.random else [])
    if spec.seeds is not None:
        varied.append(spec.seed_path)
    if len(set(varied)) != len(varied):
        dup = next(k for k in varied if varied.count(k) > 1)
        raise ScenarioError(path, dup, "varied twice (grid, random and seeds must use different paths)")
    fixed_keys = {s.partition("=")[0].strip() for s in fixed}
    for key in varied:
        if key in fixed_keys:
            raise ScenarioError(path, key, "both fixed (set / --set) and varied")
    key0 = "from" if ck is not None else "scenario"
    try:
        if ck is not None:
            from quadturn.master.checkpoint import check_fork_files

            check_fork_files(ck, ck.scenario(fixed))
        else:
            load(base, fixed)
    except ScenarioError as e:
        raise ScenarioError(path, f"{key0} ({base.name}: {e.field})" if e.field else key0,
                            f"the base scenario with the fixed overrides is invalid: {e.message}") from None

    raw = sweep.raw()
    base_hash = (ck.digest[:12] if ck is not None else
                 hashlib.sha1(json.dumps(raw, sort_keys=True, default=str).encode()).hexdigest()[:12])
    for s in fixed:
        apply_override(raw, s)
    for key, values in spec.grid.items():
        _check_values(raw, sweep, key, values, path, f"grid.{key}")
    draws: list[dict[str, Any]] = [{}]
    if spec.random is not None:
        for key, dist in spec.random.parameters.items():
            _check_values(raw, sweep, key, dist.extremes(), path, f"random.parameters.{key}")
        rng = np.random.default_rng(spec.random.seed)
        draws = [{k: d.draw(rng) for k, d in spec.random.parameters.items()} for _ in range(spec.random.n)]
    seeds: list[int | None] = spec.seed_values() or [None]
    if spec.seeds is not None:
        _check_values(raw, sweep, spec.seed_path, sorted({min(seeds), max(seeds)}), path, "seed_path")

    runs: list[Run] = []
    seen: dict[str, int] = {}
    for seed, draw, *combo in itertools.product(seeds, draws, *spec.grid.values()):  # lazily: limit may stop it
        if limit is not None and len(runs) >= limit:
            break
        point = dict(zip(spec.grid, combo, strict=True))
        values = {**point, **draw}
        ov = list(fixed) + [_assign(k, v, path, f"grid.{k}") for k, v in point.items()]
        ov += [_assign(k, v, path, f"random.parameters.{k}") for k, v in draw.items()]
        if seed is not None:
            ov.append(_assign(spec.seed_path, seed, path, "seeds"))
        rid = run_id(base.name, ov)
        if rid in seen:
            raise ScenarioError(path, "random" if draw else "grid",
                                f"runs {seen[rid]} and {len(runs)} are identical ({', '.join(ov) or 'no overrides'})")
        seen[rid] = len(runs)
        runs.append(Run(len(runs), rid, values, seed, tuple(ov), command(base, ov, ck is not None)))
    sweep.fixed, sweep.runs, sweep.total, sweep.base_hash = fixed, runs, total, base_hash
    return sweep
