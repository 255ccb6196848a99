"""A generic description of a discrete-time step function's interface: the variables table.

A model is ``step(x, u, p) -> (x_next, y)``; each :class:`Variable` names a slice of ``u`` (causality
``input``), ``p`` (``parameter``) or ``y`` (``output``). The FMU's modelDescription.xml, its C value-reference
map and the master's wiring are all generated from such a table, so each fact is written once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

Causality = Literal["input", "parameter", "output"]
Variability = Literal["continuous", "discrete", "tunable", "fixed"]
VarType = Literal["Real", "Integer", "Boolean"]


@dataclass(frozen=True)
class Variable:
    """One scalar or vector variable. A vector of ``size`` n becomes FMI scalars ``name[1]`` … ``name[n]``."""

    name: str
    causality: Causality
    unit: str
    description: str
    size: int = 1
    start: float | tuple[float, ...] = 0.0
    min: float = -math.inf
    max: float = math.inf
    type: VarType = "Real"
    variability: Variability | None = None
    display_unit: str | None = None

    def __post_init__(self) -> None:
        if self.size < 1:
            raise ValueError(f"variable {self.name}: size must be >= 1")
        if isinstance(self.start, tuple) and len(self.start) != self.size:
            raise ValueError(f"variable {self.name}: {len(self.start)} start values for size {self.size}")

    @property
    def starts(self) -> tuple[float, ...]:
        """Start value of each element."""
        return self.start if isinstance(self.start, tuple) else (float(self.start),) * self.size

    @property
    def fmi_variability(self) -> Variability:
        if self.variability is not None:
            return self.variability
        if self.causality == "parameter":
            return "fixed"
        return "continuous" if self.type == "Real" else "discrete"

    def scalar_names(self) -> list[str]:
        if self.size == 1:
            return [self.name]
        return [f"{self.name}[{i + 1}]" for i in range(self.size)]


@dataclass(frozen=True)
class VariableTable:
    """The ordered variables of a step function; the order inside each causality is the vector layout."""

    variables: tuple[Variable, ...]
    n_state: int

    def of(self, causality: Causality) -> list[Variable]:
        return [v for v in self.variables if v.causality == causality]

    def size(self, causality: Causality) -> int:
        return sum(v.size for v in self.of(causality))

    def offset(self, name: str) -> tuple[Causality, int, int]:
        """(causality, first index in its vector, size) of a variable by name."""
        for causality in ("input", "parameter", "output"):
            k = 0
            for v in self.of(causality):
                if v.name == name:
                    return causality, k, v.size
                k += v.size
        raise KeyError(name)

    def __getitem__(self, name: str) -> Variable:
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(name)

    def names(self) -> list[str]:
        return [v.name for v in self.variables]
