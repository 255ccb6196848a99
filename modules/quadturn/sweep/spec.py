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

Runs are ordered seed-major (for each seed, for each draw, for each grid point, the last grid path varying
fastest), so a ``limit`` keeps whole grid blocks of the first seeds. Uniform draws are rounded to 6 significant
digits so that the rerun command states them exactly. Every run is the base scenario with its overrides, in the
order fixed, grid, random, seed; its id is a hash of the base file name and those overrides.

Errors are :class:`~quadturn.scenario.ScenarioError` naming the sweep file and the field (the CLI exits 2).
"""

from __future__ import annotations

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
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from quadturn.scenario import ScenarioError, _pydantic_error, apply_override, load, load_yaml_file, read_yaml

DIGITS = 6
"""Significant digits kept of a uniform draw."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Distribution(_Strict):
    """Exactly one of ``uniform: [lo, hi]``, ``loguniform: [lo, hi]`` (lo > 0) or ``choice: [values...]``."""

    uniform: list[float] | None = Field(default=None, min_length=2, max_length=2)
    loguniform: list[float] | None = Field(default=None, min_length=2, max_length=2)
    choice: list[Any] | None = Field(default=None, min_length=1)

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
    seed: int = Field(default=0, ge=0)
    parameters: dict[str, Distribution] = Field(min_length=1)


class SeedRange(_Strict):
    """Seeds ``start, start + 1, ..., start + count - 1``."""

    start: int = Field(default=0, ge=0)
    count: int = Field(ge=1, le=1_000_000)


class SweepFile(_Strict):
    """The sweep file's fields (see the module docstring)."""

    description: str = ""
    scenario: str
    set: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    random: Random | None = None
    seeds: list[int] | SeedRange | None = None
    seed_path: str = "terrain.seed"
    limit: int | None = Field(default=None, ge=1)

    @field_validator("grid")
    @classmethod
    def _nonempty(cls, v: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for key, values in v.items():
            if not values:
                raise ValueError(f"grid path {key!r} needs at least one value")
        return v

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v):
        if isinstance(v, list):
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


def format_value(v: Any) -> str:
    """``v`` as the YAML text ``--set`` parses back to the same value (flow style for lists and mappings)."""
    text = yaml.safe_dump(v, default_flow_style=True, width=math.inf, sort_keys=False).strip()
    if text.endswith("\n..."):
        text = text[: -len("\n...")].strip()
    elif text.endswith("..."):
        text = text[:-3].strip()
    if yaml.safe_load(text) != v:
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

    @property
    def name(self) -> str:
        return self.file.stem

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


def command(scenario: Path, overrides: list[str] | tuple[str, ...]) -> str:
    """The shell command that reruns one run alone."""
    parts = ["quadturn", "run", _display_path(scenario)]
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


def _check_path(raw: dict[str, Any], base: Path, fixed: list[str], key: str, value: Any, file: Path,
                fld: str) -> None:
    """Reject a path that cannot be applied or that names an unknown key (a typo, whatever the value)."""
    data = yaml.safe_load(yaml.safe_dump(raw))
    try:
        apply_override(data, f"{key}={format_value(value)}")
    except ValueError as e:
        raise ScenarioError(file, fld, str(e).removeprefix("--set ")) from None
    try:
        load(base, [*fixed, f"{key}={format_value(value)}"])
    except ScenarioError as e:
        under = key == e.field or key.startswith((e.field + ".", e.field + "["))
        if "unknown" in e.message and under:
            raise ScenarioError(file, fld, f"{e.message} (in the scenario {base.name})") from None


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

    base = (path.parent / spec.scenario).resolve()
    if not base.is_file():
        raise ScenarioError(path, "scenario", f"base scenario {spec.scenario} not found next to the sweep file")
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
    try:
        load(base, fixed)
    except ScenarioError as e:
        raise ScenarioError(path, f"scenario ({base.name}: {e.field})" if e.field else "scenario",
                            f"the base scenario with the fixed overrides is invalid: {e.message}") from None

    raw = read_yaml(base)
    base_hash = hashlib.sha1(json.dumps(raw, sort_keys=True, default=str).encode()).hexdigest()[:12]
    for s in fixed:
        apply_override(raw, s)
    for key, values in spec.grid.items():
        _check_path(raw, base, fixed, key, values[0], path, f"grid.{key}")
    draws: list[dict[str, Any]] = [{}]
    if spec.random is not None:
        rng = np.random.default_rng(spec.random.seed)
        draws = [{k: d.draw(rng) for k, d in spec.random.parameters.items()} for _ in range(spec.random.n)]
        for key in spec.random.parameters:
            _check_path(raw, base, fixed, key, draws[0][key], path, f"random.parameters.{key}")
    seeds: list[int | None] = spec.seed_values() or [None]
    if spec.seeds is not None:
        _check_path(raw, base, fixed, spec.seed_path, seeds[0], path, "seed_path")

    grid = [dict(zip(spec.grid, combo, strict=True)) for combo in itertools.product(*spec.grid.values())]
    runs: list[Run] = []
    seen: dict[str, int] = {}
    limit = limit if limit is not None else spec.limit
    total = len(seeds) * len(draws) * len(grid)
    for seed, draw, point in itertools.product(seeds, draws, grid):
        if limit is not None and len(runs) >= limit:
            break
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
        runs.append(Run(len(runs), rid, values, seed, tuple(ov), command(base, ov)))
    return Sweep(path, spec, base, fixed, runs, total, base_hash)
