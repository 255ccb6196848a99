"""``documentation/index.html`` of an FMU, generated from its variables table (the one source of its names,
units, ranges and meanings), plus the model's own sections (what it does, its reference, how to connect it)."""

from __future__ import annotations

import html
import math

from quadturn.fmu.codegen import scalars
from quadturn.fmu.modeldescription import FMI3_TYPES, fmi3_value_references
from quadturn.varspec import Variable, VariableTable


def _range(v: Variable) -> str:
    if v.type == "Boolean":
        return "0 (false) or 1 (true)"
    if not math.isfinite(v.min) and not math.isfinite(v.max):
        return "any finite value"
    lo = "−∞" if not math.isfinite(v.min) else f"{v.min:g}"
    hi = "∞" if not math.isfinite(v.max) else f"{v.max:g}"
    return f"[{lo}, {hi}]"


def _start(v: Variable) -> str:
    if v.causality == "output":
        return "calculated"
    vals = [("true" if x else "false") if v.type == "Boolean" else f"{x:g}" for x in v.starts]
    return vals[0] if len(set(vals)) == 1 else ", ".join(vals)


def _references(table: VariableTable, v: Variable, fmi_version: int, scalar: bool) -> str:
    """The variable's value reference(s) in this FMU."""
    if fmi_version == 3 and not scalar:
        return str(fmi3_value_references(table)[v.name])
    vrs = [s.vr + (1 if fmi_version == 3 else 0) for s in scalars(table) if s.var is v]
    return str(vrs[0]) if len(vrs) == 1 else f"{vrs[0]}–{vrs[-1]}"


def _names(v: Variable, fmi_version: int, scalar: bool) -> str:
    if v.size == 1:
        return v.name
    if fmi_version == 3 and not scalar:
        return f"{v.name} (array [{v.size}])"
    return f"{v.name}[1] … {v.name}[{v.size}]"


def _paragraphs(text: str) -> str:
    return "\n".join(f"<p>{html.escape(p.strip())}</p>" for p in text.split("\n\n") if p.strip())


def index_html(table: VariableTable, model_identifier: str, *, fmi_version: int, dt: float, description: str,
               sections: tuple[tuple[str, str], ...] = (), binaries: tuple[tuple[str, str, str], ...] = (),
               scalar: bool = False) -> bytes:
    """The page's bytes. ``sections``: (heading, text; blank lines separate paragraphs) of the model;
    ``binaries``: (platform folder, binary file, compiler version line) of each binary inside the FMU."""
    variant = f"FMI {fmi_version}.0 Co-Simulation" + (", every array element a scalar" if scalar else "")
    types = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean"} if fmi_version == 2 else FMI3_TYPES
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           f"<title>{html.escape(model_identifier)}</title>",
           "<style>body{font-family:sans-serif;max-width:72em;margin:1em auto;padding:0 1em}"
           "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:2px 6px;text-align:left;"
           "vertical-align:top}</style>", "</head>", "<body>",
           f"<h1>{html.escape(model_identifier)}</h1>", f"<p>{html.escape(variant)}; sample time {dt:g} s.</p>",
           _paragraphs(description)]
    for heading, text in sections:
        out += [f"<h2>{html.escape(heading)}</h2>", _paragraphs(text)]
    out += ["<h2>Variables</h2>",
            "<p>Inputs and parameters outside their range, NaN or infinite are refused (Discard, with a log line); "
            "outputs are computed.</p>"]
    for causality, title in (("input", "Inputs"), ("parameter", "Parameters"), ("output", "Outputs")):
        out += [f"<h3>{title}</h3>", "<table>",
                "<tr><th>name</th><th>value reference</th><th>type</th><th>unit</th><th>range</th>"
                "<th>start</th><th>variability</th><th>meaning</th></tr>"]
        for v in table.of(causality):
            unit = v.unit + (f" (shown in {v.display_unit})" if v.display_unit else "")
            cells = (_names(v, fmi_version, scalar), _references(table, v, fmi_version, scalar), types[v.type],
                     unit if v.type == "Real" else "", _range(v), _start(v), v.fmi_variability, v.description)
            out.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in cells) + "</tr>")
        out.append("</table>")
    if binaries:
        out += ["<h2>Binaries</h2>", "<table>", "<tr><th>platform</th><th>file</th><th>compiler</th></tr>"]
        out += ["<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in binaries]
        out += ["</table>", "<p>The sources of all binaries are in <code>sources/</code>; the licenses in "
                "<code>licenses/</code>.</p>"]
    out += ["</body>", "</html>", ""]
    return "\n".join(out).encode()
