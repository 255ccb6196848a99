"""modelDescription.xml (FMI 2.0 or 3.0 Co-Simulation), the FMI 3.0 buildDescription.xml and the interface GUID
(the FMI 3.0 instantiation token), generated from a variables table."""

from __future__ import annotations

import hashlib
import json
import math
import re
import uuid

from lxml import etree

from quadturn.fmu.codegen import Scalar, scalars
from quadturn.varspec import Variable, VariableTable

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

FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def log_categories(prefix: str = "fmi2") -> dict[str, str]:
    """The wrappers' log categories; ``prefix`` is ``fmi2`` or ``fmi3``."""
    return {
        "logStatusError": f"Calls that returned {prefix}Error (always logged)",
        "logStatusDiscard": f"Calls that returned {prefix}Discard, e.g. rejected values (always logged)",
        "logCalls": f"Every {prefix} call (only with debug logging on)",
    }


LOG_CATEGORIES = log_categories()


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


def _value_attrs(v: Variable, starts: list[float] | tuple[float, ...]) -> dict[str, str]:
    """unit, displayUnit, min, max and start (space-separated for an array) of a variable's type element."""
    attrs: dict[str, str] = {}
    integer = v.type != "Real"
    if v.type == "Real":
        attrs["unit"] = v.unit
        if v.display_unit:
            attrs["displayUnit"] = v.display_unit
    if v.type != "Boolean":
        if math.isfinite(v.min):
            attrs["min"] = _num(v.min, integer)
        if math.isfinite(v.max):
            attrs["max"] = _num(v.max, integer)
    if v.causality != "output":
        attrs["start"] = " ".join(("true" if x else "false") if v.type == "Boolean" else _num(x, integer)
                                  for x in starts)
    return attrs


def interface_guid(table: VariableTable, model_identifier: str, dt: float, fmi_version: int = 2,
                   scalar: bool = False) -> str:
    """A GUID that is a pure function of the interface: it changes iff a variable, unit, bound, start,
    the state size, the sample time, the FMI version or (FMI 3.0) the scalar layout changes."""
    items = [[s.vr, s.name, s.var.type, s.var.causality, s.var.fmi_variability, s.var.unit, s.var.display_unit,
              repr(s.var.min), repr(s.var.max), repr(s.start) if s.var.causality != "output" else None]
             for s in scalars(table)]
    layout = f"{fmi_version}.0-cs" + ("-scalar" if scalar else "")
    blob = json.dumps({"fmi": layout, "id": model_identifier, "dt": repr(dt), "nx": table.n_state,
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

    _unit_definitions(root, table)
    _common_tail(root, "fmi2", dt, stop_time)

    mv = etree.SubElement(root, "ModelVariables")
    output_index: list[tuple[int, int]] = []
    input_index: dict[int, int] = {}
    for s in scalars(table):
        v = s.var
        sv = etree.SubElement(mv, "ScalarVariable", **_variable_attrs(v, s.name, s.vr, _element_description(s)))
        t_attrs = _value_attrs(v, [s.start])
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


def _unit_definitions(root: etree._Element, table: VariableTable, extra: tuple[str, ...] = ()) -> None:
    """UnitDefinitions of the table's Real units and ``extra`` units (e.g. ``s`` of FMI 3.0's ``time``)."""
    units_el = etree.SubElement(root, "UnitDefinitions")
    units = _real_units(table)
    for unit in extra:
        units.setdefault(unit, set())
    for unit, displays in sorted(units.items()):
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


def _common_tail(root: etree._Element, prefix: str, dt: float, stop_time: float) -> None:
    """LogCategories and DefaultExperiment."""
    cats = etree.SubElement(root, "LogCategories")
    for name, text in log_categories(prefix).items():
        etree.SubElement(cats, "Category", name=name, description=text)
    etree.SubElement(root, "DefaultExperiment", startTime="0.0", stopTime=repr(float(stop_time)),
                     stepSize=repr(float(dt)))


def fmi3_value_references(table: VariableTable, scalar: bool = False) -> dict[str, int]:
    """FMI 3.0 value reference of each table variable (a whole array): 1, 2, ... in table order; 0 is time. With
    ``scalar`` each element is its own variable under its FMI 2.0 name (``q[1]``), 1, 2, ... in FMI 2.0 order."""
    if scalar:
        return {s.name: k + 1 for k, s in enumerate(scalars(table))}
    return {v.name: k + 1 for k, v in enumerate(table.variables)}


def _element_description(s: Scalar) -> str:
    """A scalar's description: its variable's, with the 1-based element number of a vector."""
    v = s.var
    return v.description if v.size == 1 or not v.description else f"{v.description} [{s.element + 1}]"


def _variable_attrs(v: Variable, name: str, vr: int, description: str) -> dict[str, str]:
    attrs = {"name": name, "valueReference": str(vr), "causality": v.causality, "variability": v.fmi_variability}
    if description:
        attrs["description"] = description
    if v.causality == "parameter":
        attrs["initial"] = "exact"
    elif v.causality == "output":
        attrs["initial"] = "calculated"
    return attrs


def model_description3(table: VariableTable, model_identifier: str, token: str, dt: float, *,
                       dependencies: list[list[int]], description: str = "", stop_time: float = 10.0,
                       generation_tool: str = "quadturn.fmu", scalar: bool = False) -> bytes:
    """The FMI 3.0 Co-Simulation modelDescription.xml bytes: vector variables as arrays (``<Dimension>``), or with
    ``scalar`` one scalar variable per element under its FMI 2.0 name (for importers without arrays); Integer as
    Int32, value references from :func:`fmi3_value_references`. ``dependencies[j]``: 0-based input indices output
    element j depends on (merged per array)."""
    root = etree.Element("fmiModelDescription", fmiVersion="3.0", modelName=model_identifier,
                         instantiationToken=token, description=description, generationTool=generation_tool,
                         variableNamingConvention="structured")
    etree.SubElement(root, "CoSimulation", modelIdentifier=model_identifier, needsExecutionTool="false",
                     canBeInstantiatedOnlyOncePerProcess="false", canGetAndSetFMUState="true",
                     canSerializeFMUState="true", providesDirectionalDerivatives="true",
                     providesAdjointDerivatives="true", providesPerElementDependencies="false",
                     canHandleVariableCommunicationStepSize="true", fixedInternalStepSize=repr(float(dt)),
                     maxOutputDerivativeOrder="0", providesIntermediateUpdate="false",
                     mightReturnEarlyFromDoStep="false", canReturnEarlyAfterIntermediateUpdate="false",
                     hasEventMode="false", providesEvaluateDiscreteStates="false")
    _unit_definitions(root, table, extra=("s",))
    _common_tail(root, "fmi3", dt, stop_time)

    vrs = fmi3_value_references(table, scalar)
    all_scalars = scalars(table)
    input_vr = {s.index: vrs[s.name if scalar else s.var.name] for s in all_scalars if s.var.causality == "input"}
    mv = etree.SubElement(root, "ModelVariables")
    etree.SubElement(mv, "Float64", name="time", valueReference="0", causality="independent",
                     variability="continuous", description="Simulation time", unit="s")
    outputs: list[tuple[int, list[int]]] = []  # (vr, 0-based y indices)
    if scalar:
        for s in all_scalars:
            v = s.var
            attrs = _variable_attrs(v, s.name, vrs[s.name], _element_description(s))
            attrs.update(_value_attrs(v, [s.start]))
            etree.SubElement(mv, FMI3_TYPES[v.type], **attrs)
            if v.causality == "output":
                outputs.append((vrs[s.name], [s.index]))
    else:
        for v in table.variables:
            attrs = _variable_attrs(v, v.name, vrs[v.name], v.description)
            attrs.update(_value_attrs(v, v.starts))
            el = etree.SubElement(mv, FMI3_TYPES[v.type], **attrs)
            if v.size > 1:
                etree.SubElement(el, "Dimension", start=str(v.size))
            if v.causality == "output":
                _, first, size = table.offset(v.name)
                outputs.append((vrs[v.name], list(range(first, first + size))))

    ms = etree.SubElement(root, "ModelStructure")
    for vr, rows in outputs:
        deps = sorted({input_vr[i] for j in rows for i in dependencies[j]})
        etree.SubElement(ms, "Output", valueReference=str(vr), dependencies=" ".join(map(str, deps)),
                         dependenciesKind=" ".join(["dependent"] * len(deps)))
    for vr, _ in outputs:
        etree.SubElement(ms, "InitialUnknown", valueReference=str(vr))
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def build_description(model_identifier: str, source_files: list[str]) -> bytes:
    """``sources/buildDescription.xml`` of an FMI 3.0 source FMU (C99, no defines or include folders)."""
    root = etree.Element("fmiBuildDescription", fmiVersion="3.0")
    build = etree.SubElement(root, "BuildConfiguration", modelIdentifier=model_identifier)
    files = etree.SubElement(build, "SourceFileSet", language="C99")
    for f in source_files:
        etree.SubElement(files, "SourceFile", name=f)
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")
