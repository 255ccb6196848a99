"""modelDescription.xml (FMI 2.0 Co-Simulation) and the interface GUID, generated from a variables table."""

from __future__ import annotations

import hashlib
import json
import math
import re
import uuid

from lxml import etree

from quadturn.fmu.codegen import scalars
from quadturn.varspec import VariableTable

BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
"""The SI base units FMI 2.0 BaseUnit exponents refer to (plus rad)."""

_SYMBOLS: dict[str, tuple[float, dict[str, int]]] = {
    "1": (1.0, {}), "kg": (1.0, {"kg": 1}), "g": (1e-3, {"kg": 1}), "m": (1.0, {"m": 1}),
    "mm": (1e-3, {"m": 1}), "cm": (1e-2, {"m": 1}), "km": (1e3, {"m": 1}), "s": (1.0, {"s": 1}),
    "ms": (1e-3, {"s": 1}), "min": (60.0, {"s": 1}), "h": (3600.0, {"s": 1}), "A": (1.0, {"A": 1}),
    "K": (1.0, {"K": 1}), "mol": (1.0, {"mol": 1}), "cd": (1.0, {"cd": 1}), "rad": (1.0, {"rad": 1}),
    "deg": (math.pi / 180.0, {"rad": 1}), "N": (1.0, {"kg": 1, "m": 1, "s": -2}),
    "Hz": (1.0, {"s": -1}), "W": (1.0, {"kg": 1, "m": 2, "s": -3}), "J": (1.0, {"kg": 1, "m": 2, "s": -2}),
    "Pa": (1.0, {"kg": 1, "m": -1, "s": -2}), "V": (1.0, {"kg": 1, "m": 2, "s": -3, "A": -1}),
}

LOG_CATEGORIES = {
    "logStatusError": "Calls that returned fmi2Error (always logged)",
    "logStatusDiscard": "Calls that returned fmi2Discard, e.g. rejected values (always logged)",
    "logCalls": "Every fmi2 call (only with debug logging on)",
}


def parse_unit(unit: str) -> tuple[float, dict[str, int]]:
    """(factor to SI, base-unit exponents) of a unit like ``N.m.s/rad``, ``N/(m.rad)``, ``1/m``, ``m2`` or ``s-1``."""
    tokens = re.findall(r"[A-Za-z]+-?\d*|1|[./()]", unit.replace(" ", ""))
    if "".join(tokens) != unit.replace(" ", ""):
        raise ValueError(f"cannot parse unit {unit!r}")
    pos = 0

    def product() -> tuple[float, dict[str, int]]:
        nonlocal pos
        factor, exps = factor_term()
        while pos < len(tokens) and tokens[pos] in "./":
            op = tokens[pos]
            pos += 1
            f2, e2 = factor_term()
            sign = 1 if op == "." else -1
            factor *= f2**sign
            for k, n in e2.items():
                exps[k] = exps.get(k, 0) + sign * n
        return factor, {k: n for k, n in exps.items() if n}

    def factor_term() -> tuple[float, dict[str, int]]:
        nonlocal pos
        tok = tokens[pos]
        pos += 1
        if tok == "(":
            result = product()
            if pos >= len(tokens) or tokens[pos] != ")":
                raise ValueError(f"unbalanced parentheses in unit {unit!r}")
            pos += 1
            return result
        m = re.fullmatch(r"([A-Za-z]+|1)(-?\d+)?", tok)
        if not m or m.group(1) not in _SYMBOLS:
            raise ValueError(f"unknown unit symbol {tok!r} in {unit!r}")
        power = int(m.group(2)) if m.group(2) else 1
        f, e = _SYMBOLS[m.group(1)]
        return f**power, {k: n * power for k, n in e.items()}

    result = product()
    if pos != len(tokens):
        raise ValueError(f"cannot parse unit {unit!r}")
    return result


def _real_units(table: VariableTable) -> dict[str, set[str]]:
    units: dict[str, set[str]] = {}
    for v in table.variables:
        if v.type == "Real":
            units.setdefault(v.unit, set())
            if v.display_unit:
                units[v.unit].add(v.display_unit)
    return units


def _num(value: float, integer: bool) -> str:
    return str(int(value)) if integer else repr(float(value))


def interface_guid(table: VariableTable, model_identifier: str, dt: float) -> str:
    """A GUID that is a pure function of the interface: it changes iff a variable, unit, bound, start,
    the state size or the sample time changes."""
    items = [[s.vr, s.name, s.var.type, s.var.causality, s.var.fmi_variability, s.var.unit, s.var.display_unit,
              repr(s.var.min), repr(s.var.max), repr(s.start) if s.var.causality != "output" else None]
             for s in scalars(table)]
    blob = json.dumps({"fmi": "2.0-cs", "id": model_identifier, "dt": repr(dt), "nx": table.n_state,
                       "vars": items}, sort_keys=True)
    digest = hashlib.sha256(blob.encode()).digest()
    return "{" + str(uuid.UUID(bytes=digest[:16], version=5)) + "}"


def model_description(table: VariableTable, model_identifier: str, guid: str, dt: float, *,
                      dependencies: list[list[int]], source_files: list[str], description: str = "",
                      stop_time: float = 10.0, generation_tool: str = "quadturn.fmu") -> bytes:
    """The modelDescription.xml bytes. ``dependencies[j]``: 0-based input indices output element j depends on."""
    root = etree.Element("fmiModelDescription", fmiVersion="2.0", modelName=model_identifier, guid=guid,
                         description=description, generationTool=generation_tool,
                         variableNamingConvention="structured", numberOfEventIndicators="0")
    cs = etree.SubElement(root, "CoSimulation", modelIdentifier=model_identifier, needsExecutionTool="false",
                          canHandleVariableCommunicationStepSize="true", canInterpolateInputs="false",
                          maxOutputDerivativeOrder="0", canRunAsynchronuously="false",
                          canBeInstantiatedOnlyOncePerProcess="false", canNotUseMemoryManagementFunctions="false",
                          canGetAndSetFMUstate="true", canSerializeFMUstate="true",
                          providesDirectionalDerivative="true")
    files = etree.SubElement(cs, "SourceFiles")
    for f in source_files:
        etree.SubElement(files, "File", name=f)

    units_el = etree.SubElement(root, "UnitDefinitions")
    for unit, displays in sorted(_real_units(table).items()):
        factor, exps = parse_unit(unit)
        u_el = etree.SubElement(units_el, "Unit", name=unit)
        base = {k: str(exps[k]) for k in BASE_UNITS if k in exps}
        if factor != 1.0:
            base["factor"] = repr(factor)
        etree.SubElement(u_el, "BaseUnit", **base)
        for d in sorted(displays):
            d_factor, d_exps = parse_unit(d)
            if d_exps != exps:
                raise ValueError(f"display unit {d!r} is not compatible with unit {unit!r}")
            etree.SubElement(u_el, "DisplayUnit", name=d, factor=repr(factor / d_factor))

    cats = etree.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        etree.SubElement(cats, "Category", name=name, description=text)
    etree.SubElement(root, "DefaultExperiment", startTime="0.0", stopTime=repr(float(stop_time)),
                     stepSize=repr(float(dt)))

    mv = etree.SubElement(root, "ModelVariables")
    output_index: list[tuple[int, int]] = []
    input_index: dict[int, int] = {}
    for s in scalars(table):
        v = s.var
        attrs = {"name": s.name, "valueReference": str(s.vr), "causality": v.causality,
                 "variability": v.fmi_variability}
        if v.description:
            attrs["description"] = v.description if v.size == 1 else f"{v.description} [{s.element + 1}]"
        if v.causality == "parameter":
            attrs["initial"] = "exact"
        elif v.causality == "output":
            attrs["initial"] = "calculated"
        sv = etree.SubElement(mv, "ScalarVariable", **attrs)
        t_attrs: dict[str, str] = {}
        integer = v.type != "Real"
        if v.type == "Real":
            t_attrs["unit"] = v.unit
            if v.display_unit:
                t_attrs["displayUnit"] = v.display_unit
        if v.type != "Boolean":
            if math.isfinite(v.min):
                t_attrs["min"] = _num(v.min, integer)
            if math.isfinite(v.max):
                t_attrs["max"] = _num(v.max, integer)
        if v.causality != "output":
            t_attrs["start"] = ("true" if s.start else "false") if v.type == "Boolean" else _num(s.start, integer)
        etree.SubElement(sv, v.type, **t_attrs)
        position = len(mv)  # 1-based ScalarVariable index
        if v.causality == "input":
            input_index[s.index] = position
        elif v.causality == "output":
            output_index.append((s.index, position))

    ms = etree.SubElement(root, "ModelStructure")
    outs = etree.SubElement(ms, "Outputs")
    for y_index, position in output_index:
        deps = [input_index[i] for i in dependencies[y_index]]
        etree.SubElement(outs, "Unknown", index=str(position), dependencies=" ".join(map(str, deps)),
                         dependenciesKind=" ".join(["dependent"] * len(deps)))
    inits = etree.SubElement(ms, "InitialUnknowns")
    for _, position in output_index:
        etree.SubElement(inits, "Unknown", index=str(position))
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")
