"""C code generation for the generic CasADi co-simulation wrapper: CasADi functions, config.h and model.c."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from quadturn.varspec import Variable, VariableTable

_KIND = {"input": "VK_INPUT", "parameter": "VK_PARAMETER", "output": "VK_OUTPUT"}
_TYPE = {"Real": "VT_REAL", "Integer": "VT_INTEGER", "Boolean": "VT_BOOLEAN"}


@dataclass(frozen=True)
class Scalar:
    """One FMI scalar variable: element ``element`` (0-based) of table variable ``var``."""

    vr: int
    name: str
    var: Variable
    element: int
    index: int

    @property
    def start(self) -> float:
        return self.var.starts[self.element]


def scalars(table: VariableTable) -> list[Scalar]:
    """The table's FMI scalars in value-reference order (table order, vector elements in sequence)."""
    out: list[Scalar] = []
    offsets = {"input": 0, "parameter": 0, "output": 0}
    for v in table.variables:
        for e, name in enumerate(v.scalar_names()):
            out.append(Scalar(len(out), name, v, e, offsets[v.causality] + e))
        offsets[v.causality] += v.size
    return out


def check_functions(init_fn: ca.Function, step_fn: ca.Function, table: VariableTable) -> None:
    """Raise ValueError unless ``init(p) -> x0`` and ``step(x, u, p) -> (x_next, y)`` match the table."""
    nx, nu, np_, ny = table.n_state, table.size("input"), table.size("parameter"), table.size("output")
    if (init_fn.n_in(), init_fn.n_out()) != (1, 1):
        raise ValueError(f"init must map p -> x0, got {init_fn.n_in()} inputs and {init_fn.n_out()} outputs")
    if (step_fn.n_in(), step_fn.n_out()) != (3, 2):
        raise ValueError(f"step must map (x, u, p) -> (x_next, y), got {step_fn.n_in()} -> {step_fn.n_out()}")
    expected = [
        ("init input p", init_fn.size_in(0), np_), ("init output x0", init_fn.size_out(0), nx),
        ("step input x", step_fn.size_in(0), nx), ("step input u", step_fn.size_in(1), nu),
        ("step input p", step_fn.size_in(2), np_), ("step output x_next", step_fn.size_out(0), nx),
        ("step output y", step_fn.size_out(1), ny),
    ]
    for what, shape, n in expected:
        if tuple(shape) != (n, 1) and not (n == 0 and 0 in shape):
            raise ValueError(f"{what} has shape {shape}, the table needs ({n}, 1)")


def wrapped_functions(init_fn: ca.Function, step_fn: ca.Function, table: VariableTable,
                      model_identifier: str) -> tuple[ca.Function, ca.Function, ca.Function, ca.Function]:
    """Dense, model-identifier-named ``init``, ``step``, forward ``fwd`` and reverse ``adj`` functions.

    ``fwd(x, u, p, du, dp) -> dy`` is the forward directional derivative of y w.r.t. (u, p) at (x, u, p);
    ``adj(x, u, p, ybar) -> (ubar, pbar)`` the reverse (adjoint) one, ``[ubar; pbar] = J^T ybar``.
    """
    check_functions(init_fn, step_fn, table)
    nx, nu, np_ = table.n_state, table.size("input"), table.size("parameter")
    x, u, p = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("p", np_)
    du, dp = ca.MX.sym("du", nu), ca.MX.sym("dp", np_)
    init = ca.Function(f"{model_identifier}_init", [p], [ca.densify(init_fn(p))], ["p"], ["x0"])
    x_next, y = step_fn(x, u, p)
    step = ca.Function(f"{model_identifier}_step", [x, u, p], [ca.densify(x_next), ca.densify(y)],
                       ["x", "u", "p"], ["x_next", "y"])
    fwd1 = step_fn.forward(1)
    dy = fwd1(x, u, p, x_next, y, ca.DM.zeros(nx, 1), du, dp)[1]
    fwd = ca.Function(f"{model_identifier}_fwd", [x, u, p, du, dp], [ca.densify(dy)],
                      ["x", "u", "p", "du", "dp"], ["dy"])
    ybar = ca.MX.sym("ybar", table.size("output"))
    adj1 = step_fn.reverse(1)(x, u, p, x_next, y, ca.DM.zeros(nx, 1), ybar)
    adj = ca.Function(f"{model_identifier}_adj", [x, u, p, ybar], [ca.densify(adj1[1]), ca.densify(adj1[2])],
                      ["x", "u", "p", "ybar"], ["ubar", "pbar"])
    return init, step, fwd, adj


def output_dependencies(step_fn: ca.Function) -> list[list[int]]:
    """For each element of y, the 0-based indices of the u elements it depends on structurally."""
    sp = step_fn.sparsity_jac(1, 1)
    rows, cols = sp.get_triplet()
    deps: list[list[int]] = [[] for _ in range(sp.size1())]
    for r, c in zip(rows, cols, strict=True):
        deps[r].append(c)
    return [sorted(d) for d in deps]


def _c_double(value: float) -> str:
    if math.isinf(value):
        return "INFINITY" if value > 0 else "(-INFINITY)"
    if math.isnan(value):
        raise ValueError("NaN in the variables table")
    return float(value).hex()


def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def write_casadi_c(functions: tuple[ca.Function, ...], model_identifier: str, out_dir: Path) -> str:
    """Generate ``<model_identifier>_casadi.c`` and its header into out_dir; returns the C file name."""
    name = f"{model_identifier}_casadi"
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": True, "casadi_int": "int"})
    for f in functions:
        cg.add(f)
    cg.generate(str(out_dir) + "/")
    return f"{name}.c"


def config_h(table: VariableTable, model_identifier: str, guid: str, dt: float,
             functions: tuple[ca.Function, ...], scalar: bool = False) -> str:
    """The per-model config.h: identity, sizes and sample time (``scalar``: one FMI 3.0 variable per element)."""
    sz = {k: max(getattr(f, f"sz_{k}")() for f in functions) for k in ("arg", "res", "iw", "w")}
    lines = [
        "/* Generated by quadturn.fmu.codegen: the identity and sizes of one model. */",
        "#ifndef CASADI_CS_CONFIG_H", "#define CASADI_CS_CONFIG_H", "",
        f"#define MODEL_IDENTIFIER {model_identifier}",
        f"#define MODEL_IDENTIFIER_STR {_c_string(model_identifier)}",
        f"#define MODEL_GUID {_c_string(guid)}",
        f"#define MODEL_DT {_c_double(dt)} /* {dt!r} s */",
        f"#define MODEL_NX {table.n_state}",
        f"#define MODEL_NU {table.size('input')}",
        f"#define MODEL_NP {table.size('parameter')}",
        f"#define MODEL_NY {table.size('output')}",
        f"#define MODEL_N_VARS {len(scalars(table))}",
        f"#define MODEL_N_ARRAYS {len(scalars(table)) if scalar else len(table.variables)}",
        *(f"#define MODEL_SZ_{k.upper()} {v}" for k, v in sz.items()),
        "", "#endif", "",
    ]
    return "\n".join(lines)


def model_c(table: VariableTable, model_identifier: str, scalar: bool = False) -> str:
    """The per-model model.c: the variable tables (scalars, and the FMI 3.0 variables: whole table variables, or
    with ``scalar`` every element on its own) as C data and thin calls into the CasADi code."""
    mid = model_identifier
    rows = []
    for s in scalars(table):
        v = s.var
        tunable = int(v.causality == "parameter" and v.fmi_variability == "tunable")
        start = s.start if v.causality != "output" else 0.0
        rows.append(f"    {{{s.vr}, {_KIND[v.causality]}, {_TYPE[v.type]}, {s.index}, {tunable}, "
                    f"{_c_double(v.min)}, {_c_double(v.max)}, {_c_double(start)}, {_c_string(s.name)}}},")
    arrays = [f"    {{{s.vr}, {1 if scalar else s.var.size}, {_c_string(s.name if scalar else s.var.name)}}},"
              for s in scalars(table) if scalar or s.element == 0]
    return "\n".join([
        "/* Generated by quadturn.fmu.codegen: the variable tables and the calls into the CasADi code. */",
        "#include <math.h>", "", '#include "config.h"', '#include "model.h"', f'#include "{mid}_casadi.h"', "",
        "const ModelVariable MODEL_VARIABLES[MODEL_N_VARS] = {", *rows, "};", "",
        "const ModelArray MODEL_ARRAYS[MODEL_N_ARRAYS] = {", *arrays, "};", "",
        "int model_init(ModelWork *work, const double *p, double *x) {",
        "    work->arg[0] = p;", "    work->res[0] = x;",
        f"    return {mid}_init(work->arg, work->res, work->iw, work->w, 0);", "}", "",
        "int model_step(ModelWork *work, const double *x, const double *u, const double *p, double *x_next,"
        " double *y) {",
        "    work->arg[0] = x;", "    work->arg[1] = u;", "    work->arg[2] = p;",
        "    work->res[0] = x_next;", "    work->res[1] = y;",
        f"    return {mid}_step(work->arg, work->res, work->iw, work->w, 0);", "}", "",
        "int model_fwd(ModelWork *work, const double *x, const double *u, const double *p, const double *du,",
        "              const double *dp, double *dy) {",
        "    work->arg[0] = x;", "    work->arg[1] = u;", "    work->arg[2] = p;",
        "    work->arg[3] = du;", "    work->arg[4] = dp;", "    work->res[0] = dy;",
        f"    return {mid}_fwd(work->arg, work->res, work->iw, work->w, 0);", "}", "",
        "int model_adj(ModelWork *work, const double *x, const double *u, const double *p, const double *ybar,",
        "              double *ubar, double *pbar) {",
        "    work->arg[0] = x;", "    work->arg[1] = u;", "    work->arg[2] = p;", "    work->arg[3] = ybar;",
        "    work->res[0] = ubar;", "    work->res[1] = pbar;",
        f"    return {mid}_adj(work->arg, work->res, work->iw, work->w, 0);", "}", "",
    ])
