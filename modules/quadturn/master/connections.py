"""Connections: ``"SOURCE -> TARGET"`` between plant signals and FMU variables, resolved and checked by name.

Endpoints are ``plant.<signal>`` or ``<fmu>.<variable>``, whole vectors (``plant.q``) or one element, 1-based like
the FMI scalar names (``ctrl.q_ref[3]``, ``plant.rpy[1]`` is the roll). A source is a plant signal
(:data:`quadturn.plant.SIGNALS`) or an FMU output; a target is a plant input (``plant.tau``) or an FMU input;
both sides must have the same number of elements and every element pair compatible types
(:func:`compatible`: a float target takes any number, an integer target an integer or Boolean source whose range it
holds, a Boolean target a Boolean; String and Binary variables are not connected). Each target element is driven
at most once. An FMU reads the outputs of FMUs stepped before it in the same communication step, and those of
FMUs stepped after it (or its own) from the previous step (0 at initialisation).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from quadturn.master.slave import Model, Scalar
from quadturn.scenario import CTRL, PLANT

_ENDPOINT = re.compile(r"^\s*([A-Za-z_]\w*)\.([A-Za-z_][\w.]*?)(?:\[(\d+)\])?\s*$")


class ConnectionError_(ValueError):
    """A connection (or signal name) that cannot be resolved: ``field`` is the scenario path, ``message`` why."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


@dataclass(frozen=True)
class Endpoint:
    """A resolved endpoint: ``owner`` is ``plant`` or an FMU name; ``elements`` are plant indices (into the
    signal/input vector's flat array) or FMU scalars."""

    text: str
    owner: str
    variable: str
    elements: tuple  # tuple[int, ...] for the plant, tuple[Scalar, ...] for an FMU
    units: tuple[str, ...]
    labels: tuple[str, ...]

    @property
    def size(self) -> int:
        return len(self.elements)


def compatible(source: Scalar | None, target: Scalar | None) -> bool:
    """Whether a connection can carry ``source``'s values into ``target`` unchanged (None: a plant signal or input,
    a float)."""
    if (source is not None and not source.numeric) or (target is not None and not target.numeric):
        return False
    if target is None or target.is_float:
        return True
    if source is None or source.is_float:
        return False
    lo, hi = source.value_range
    tlo, thi = target.value_range
    return tlo <= lo and hi <= thi and (target.type != "Boolean" or source.type == "Boolean")


def _type(x) -> str:
    return x.type if isinstance(x, Scalar) else "a plant signal (Float64)"


def parse(text: str) -> tuple[str, str, int | None]:
    """``"ctrl.q_ref[3]"`` -> ("ctrl", "q_ref", 3); raises ValueError on bad syntax."""
    m = _ENDPOINT.match(text)
    if not m:
        raise ValueError(f"{text!r} is not OWNER.VARIABLE or OWNER.VARIABLE[i]")
    return m.group(1), m.group(2), int(m.group(3)) if m.group(3) else None


def _plant_layout(table: dict[str, tuple[int, str, str]]) -> dict[str, tuple[int, int, str]]:
    out, k = {}, 0
    for name, (n, unit, _) in table.items():
        out[name] = (k, n, unit)
        k += n
    return out


class Resolver:
    """Resolves endpoint names against the plant's signal and input tables and the FMUs' model descriptions."""

    def __init__(self, plant_signals: dict, plant_inputs: dict, models: dict[str, Model]):
        self.signals = _plant_layout(plant_signals)
        self.signal_desc = {k: v[2] for k, v in plant_signals.items()}
        self.inputs = _plant_layout(plant_inputs)
        self.models = models

    def _owner_error(self, owner: str) -> str:
        return f"unknown owner {owner!r}: use 'plant' or one of the FMUs ({', '.join(self.models)})"

    def plant(self, text: str, table: dict[str, tuple[int, int, str]], what: str) -> Endpoint:
        owner, var, idx = parse(text)
        if var not in table:
            raise ValueError(f"unknown plant {what} {var!r} in {text!r} (plant {what}s: {', '.join(table)})")
        k, n, unit = table[var]
        if idx is None:
            els = tuple(range(k, k + n))
            labels = tuple(f"{PLANT}.{var}[{i + 1}]" for i in range(n)) if n > 1 else (f"{PLANT}.{var}",)
        else:
            if not 1 <= idx <= n:
                raise ValueError(f"{text!r}: element {idx} outside 1..{n} of plant.{var}")
            els = (k + idx - 1,)
            labels = (f"{PLANT}.{var}[{idx}]",) if n > 1 else (f"{PLANT}.{var}",)
        return Endpoint(text.strip(), PLANT, var, els, (unit,) * len(els), labels)

    def fmu(self, text: str) -> Endpoint:
        text = text.strip()
        owner, var, idx = parse(text)
        model = self.models[owner]
        vec = model.lookup(var if idx is None else f"{var}[{idx}]")
        if vec is None:
            whole = model.lookup(var)
            if whole is not None and idx is not None:
                raise ValueError(f"{text!r}: element {idx} outside 1..{whole.size} of {owner}.{var}")
            hint = ", ".join(model.names("input") + model.names("output"))
            raise ValueError(f"unknown variable {var!r} in {text!r} ({owner} inputs and outputs: {hint})")
        els = vec.scalars
        return Endpoint(text.strip(), owner, var, els, tuple(s.unit for s in els),
                        tuple(f"{owner}.{s.name}" for s in els))

    def source(self, text: str) -> Endpoint:
        owner, _, _ = parse(text)
        if owner == PLANT:
            return self.plant(text, self.signals, "signal")
        if owner not in self.models:
            raise ValueError(self._owner_error(owner))
        ep = self.fmu(text)
        bad = [s for s in ep.elements if s.causality != "output"]
        if bad:
            raise ValueError(f"{text!r} is an FMU {bad[0].causality}, a connection source must be an output")
        return ep

    def target(self, text: str) -> Endpoint:
        owner, _, _ = parse(text)
        if owner == PLANT:
            if parse(text)[1] in self.signals and parse(text)[1] not in self.inputs:
                raise ValueError(f"{text!r} is a plant output signal; the plant's inputs are: "
                                 f"{', '.join(self.inputs)}")
            return self.plant(text, self.inputs, "input")
        if owner not in self.models:
            raise ValueError(self._owner_error(owner))
        ep = self.fmu(text)
        bad = [s for s in ep.elements if s.causality != "input"]
        if bad:
            raise ValueError(f"{text!r} is an FMU {bad[0].causality}, a connection target must be an input "
                             "(parameters change through events)")
        return ep

    def any_signal(self, text: str) -> Endpoint:
        """For recording: a plant signal or input, or any FMU variable (output, input, parameter)."""
        owner, var, _ = parse(text)
        if owner == PLANT:
            if var in self.signals:
                return self.plant(text, self.signals, "signal")
            return self.plant(text, self.inputs, "input")
        if owner not in self.models:
            raise ValueError(self._owner_error(owner))
        return self.fmu(text)


@dataclass(frozen=True)
class Connection:
    source: Endpoint
    target: Endpoint
    field: str
    """Scenario path of the connection (``connections[2]``) or ``auto_connect``."""


def resolve(lines: list[str], resolver: Resolver, auto_connect: bool) -> list[Connection]:
    """Resolve the scenario's connections, then add the automatic ones; raise :class:`ConnectionError_`."""
    conns: list[Connection] = []
    driven: dict[tuple[str, object], str] = {}

    def add(c: Connection) -> None:
        for el in c.target.elements:
            key = (c.target.owner, el.vr if isinstance(el, Scalar) else el)
            if key in driven:
                raise ConnectionError_(c.field, f"{c.target.text} is already driven by {driven[key]}")
            driven[key] = c.field
        conns.append(c)

    for i, line in enumerate(lines):
        field = f"connections[{i}]"
        src, arrow, dst = line.partition("->")
        if not arrow:
            raise ConnectionError_(field, f"expected 'SOURCE -> TARGET', got {line!r}")
        try:
            s, t = resolver.source(src.strip()), resolver.target(dst.strip())
        except ValueError as e:
            raise ConnectionError_(field, str(e)) from None
        if s.size != t.size:
            raise ConnectionError_(field, f"size mismatch: {s.text} has {s.size} element(s), {t.text} has {t.size}")
        for a, b in zip(s.elements, t.elements, strict=True):
            sa, sb = (x if isinstance(x, Scalar) else None for x in (a, b))
            if not compatible(sa, sb):
                raise ConnectionError_(field, f"{s.text} ({_type(a)}) cannot drive {t.text} ({_type(b)}): a float "
                                       "target takes any number, an integer target an integer or Boolean of a "
                                       "range it holds, a Boolean target a Boolean; String and Binary are not "
                                       "connected")
        add(Connection(s, t, field))
    if auto_connect and CTRL in resolver.models:
        model = resolver.models[CTRL]
        for name in model.names("input"):
            if name not in resolver.signals:
                continue
            vec = model.vectors[name]
            k, n, _ = resolver.signals[name]
            if n != vec.size or not all(s.is_float for s in vec.scalars):
                continue
            for j, s in enumerate(vec.scalars):
                if (CTRL, s.vr) in driven:
                    continue
                suffix = f"[{j + 1}]" if n > 1 else ""
                add(Connection(resolver.plant(f"plant.{name}{suffix}", resolver.signals, "signal"),
                               resolver.fmu(f"{CTRL}.{name}{suffix}"), "auto_connect"))
        tau = model.vectors.get("tau")
        n_tau = resolver.inputs.get("tau", (0, 0, ""))[1]
        if tau is not None and tau.causality == "output" and tau.size == n_tau:
            for j in range(n_tau):
                if (PLANT, j) not in driven:
                    add(Connection(resolver.fmu(f"{CTRL}.tau[{j + 1}]"),
                                   resolver.plant(f"plant.tau[{j + 1}]", resolver.inputs, "input"), "auto_connect"))
    return conns
