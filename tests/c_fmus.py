"""Small hand-written C Co-Simulation FMUs (FMI 2.0 and 3.0) for the master's conformance tests.

:func:`build` writes a modelDescription.xml and one C file from a list of :class:`Var` and three C snippets, compiles
them with gcc against fmpy's FMI headers and zips the FMU. The C code sees the model as ``m`` (``m->time``) and each
variable as ``V_<name>``, a pointer to its first element in its C type (``double``, ``float``, ``int8_t`` …
``uint64_t``; FMI 2.0 Integer/Enumeration ``int``, Boolean ``int``, FMI 3.0 Boolean ``bool``, Enumeration
``int64_t``; String ``char *``; Binary ``Bin`` {pointer, size}). ``calc`` computes the outputs from the state and
inputs (run after every set, after initialisation and after each step: direct feedthrough); ``step`` advances
``m`` over ``[t, t + h]`` and may ``return REJECT`` (FMI 2.0: fmi2Discard with fmi2Terminated; FMI 3.0: an early
return at ``t`` with a request to terminate). Every other FMI function is a stub answering Error.
"""

from __future__ import annotations

import re
import subprocess
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path

C_TYPES = {2: {"Real": "double", "Integer": "int", "Enumeration": "int", "Boolean": "int", "String": "char *"},
           3: {"Float64": "double", "Float32": "float", "Int8": "int8_t", "UInt8": "uint8_t", "Int16": "int16_t",
               "UInt16": "uint16_t", "Int32": "int32_t", "UInt32": "uint32_t", "Int64": "int64_t",
               "UInt64": "uint64_t", "Boolean": "bool", "Enumeration": "int64_t", "String": "char *",
               "Binary": "Bin"}}
_ACCESS = {2: {"Real": ("Real",), "Integer": ("Integer", "Enumeration"), "Boolean": ("Boolean",),
               "String": ("String",)},
           3: {"Float64": ("Float64",), "Float32": ("Float32",), "Int8": ("Int8",), "UInt8": ("UInt8",),
               "Int16": ("Int16",), "UInt16": ("UInt16",), "Int32": ("Int32",), "UInt32": ("UInt32",),
               "Int64": ("Int64", "Enumeration"), "UInt64": ("UInt64",), "Boolean": ("Boolean",),
               "String": ("String",), "Binary": ("Binary",)}}


@dataclass(frozen=True)
class Var:
    name: str
    type: str
    causality: str  # parameter, input, output, local
    start: object = None  # a value or, for an array, a list
    size: int = 1  # FMI 3.0: > 1 is an array of one dimension
    variability: str | None = None
    extra: str = ""  # more XML attributes, e.g. 'declaredType="Mode"'


def _text(v: Var, x) -> str:
    if v.type == "Boolean":
        return "true" if x else "false"
    return repr(float(x)) if v.type in ("Real", "Float64", "Float32") else str(x)


def _c_value(v: Var, x) -> str:
    if v.type == "String":
        return '"' + str(x).replace('"', '\\"') + '"'
    if v.type == "Binary":
        data = bytes.fromhex(str(x))
        return "{(const uint8_t *)\"" + "".join(f"\\x{b:02x}" for b in data) + f"\", {len(data)}}}"
    if v.type == "Boolean":
        return "1" if x else "0"
    return repr(float(x)) if v.type in ("Real", "Float64", "Float32") else f"{int(x)}"


def _variability(v: Var) -> str:
    if v.variability:
        return v.variability
    if v.causality == "parameter":
        return "fixed"
    return "continuous" if v.type in ("Real", "Float64", "Float32") else "discrete"


def _xml(version: int, ident: str, token: str, variables: list[Var], cs_attrs: str, types_xml: str) -> str:
    rows = []
    if version == 2:
        outs = []
        for i, v in enumerate(variables):
            init = ' initial="exact"' if v.causality in ("parameter", "local") else ""
            typ = "Integer" if v.type == "Integer" else v.type
            start = f' start="{_text(v, v.start)}"' if v.start is not None and v.causality != "output" else ""
            rows.append(f'    <ScalarVariable name="{v.name}" valueReference="{i + 1}" causality="{v.causality}" '
                        f'variability="{_variability(v)}"{init}><{typ}{start} {v.extra}/></ScalarVariable>')
            if v.causality == "output":
                outs.append(f'      <Unknown index="{i + 1}"/>')
        structure = "    <Outputs>\n" + "\n".join(outs) + "\n    </Outputs>\n" if outs else ""
        return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" modelName="{ident}" '
                f'guid="{token}" numberOfEventIndicators="0">\n  <CoSimulation modelIdentifier="{ident}" {cs_attrs}/>\n'
                f'{types_xml}  <ModelVariables>\n' + "\n".join(rows) + "\n  </ModelVariables>\n  <ModelStructure>\n"
                f"{structure}  </ModelStructure>\n</fmiModelDescription>\n")
    outs = []
    rows.append('    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>')
    for i, v in enumerate(variables):
        vals = v.start if isinstance(v.start, list) else [v.start] * v.size
        dims = f'<Dimension start="{v.size}"/>' if v.size > 1 else ""
        head = (f'    <{v.type} name="{v.name}" valueReference="{i + 1}" causality="{v.causality}" '
                f'variability="{_variability(v)}" {v.extra}')
        if v.causality in ("parameter", "local") or v.causality == "input":
            head += ' initial="exact"' if v.causality != "input" else ""
        if v.type in ("String", "Binary"):
            starts = "".join(f'<Start value="{x}"/>' for x in vals) if v.causality != "output" else ""
            rows.append(f"{head}>{dims}{starts}</{v.type}>")
        else:
            start = f' start="{" ".join(_text(v, x) for x in vals)}"' if v.causality != "output" else ""
            rows.append(f"{head}{start}>{dims}</{v.type}>" if dims else f"{head}{start}/>")
        if v.causality == "output":
            outs.append(f'    <Output valueReference="{i + 1}"/>')
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="3.0" modelName="{ident}" '
            f'instantiationToken="{token}">\n  <CoSimulation modelIdentifier="{ident}" {cs_attrs}/>\n{types_xml}'
            "  <ModelVariables>\n" + "\n".join(rows) + "\n  </ModelVariables>\n  <ModelStructure>\n" + "\n".join(outs)
            + "\n  </ModelStructure>\n</fmiModelDescription>\n")


_COMMON = r"""
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#define REJECT 1
typedef struct { const uint8_t *p; size_t n; int owned; } Bin;
typedef struct { int type; size_t offset, size, elem; } VarInfo;
"""

_FMI2 = r"""
#include "fmi2Functions.h"
typedef struct { fmi2CallbackFunctions cb; char name[64]; double time; int terminated; size_t nvars;
                 unsigned char data[DATA_SIZE]; } Model;
static void say(Model *m, fmi2Status st, const char *msg) {
    if (m->cb.logger) m->cb.logger(m->cb.componentEnvironment, m->name, st, "logAll", msg); /* no % in msg */
}
static const VarInfo *find(Model *m, fmi2ValueReference vr, int access) {
    if (vr < 1 || vr > N_VARS) return NULL;
    const VarInfo *v = &VARS[vr - 1];
    return ACCESS_OK(access, v->type) ? v : NULL;
}
#define A_REAL 0
#define A_INTEGER 1
#define A_BOOLEAN 2
#define A_STRING 3
static fmi2Status access2(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, void *values, int access,
                          int set) {
    Model *m = c;
    for (size_t i = 0; i < nvr; ++i) {
        const VarInfo *v = find(m, vr[i], access);
        if (!v) { say(m, fmi2Error, "unknown value reference or wrong type"); return fmi2Error; }
        unsigned char *p = m->data + v->offset;
        if (access == A_STRING) {
            if (set) {
                char **slot = (char **)p;
                free(*slot);
                *slot = strdup(((fmi2String *)values)[i]);
            } else ((fmi2String *)values)[i] = *(char **)p;
        } else if (set) memcpy(p, (char *)values + i * v->elem, v->elem);
        else memcpy((char *)values + i * v->elem, p, v->elem);
    }
    if (set) calc(m);
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    return access2(c, vr, n, (void *)v, A_REAL, 1); }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    return access2(c, vr, n, v, A_REAL, 0); }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    return access2(c, vr, n, (void *)v, A_INTEGER, 1); }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    return access2(c, vr, n, v, A_INTEGER, 0); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    return access2(c, vr, n, (void *)v, A_BOOLEAN, 1); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    return access2(c, vr, n, v, A_BOOLEAN, 0); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    return access2(c, vr, n, (void *)v, A_STRING, 1); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    return access2(c, vr, n, v, A_STRING, 0); }
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    if (type != fmi2CoSimulation || strcmp(guid, TOKEN) != 0) return NULL;
    Model *m = calloc(1, sizeof(Model));
    m->cb = *cb;
    snprintf(m->name, sizeof m->name, "%s", name);
    init_start(m);
    calc(m);
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free_strings(c); free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol, fmi2Real t, fmi2Real t0, fmi2Boolean stop,
                               fmi2Real t1) { ((Model *)c)->time = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { init_model(c); calc(c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    Model *m = c;
    if (step(m, t, h) == REJECT) {
        m->terminated = 1;
        say(m, fmi2Discard, "step rejected");
        return fmi2Discard;
    }
    m->time = t + h;
    calc(m);
    return fmi2OK;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    *v = s == fmi2Terminated && ((Model *)c)->terminated; return fmi2OK; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    *v = ((Model *)c)->time; return fmi2OK; }
"""

_FMI3 = r"""
#include "fmi3Functions.h"
typedef struct { fmi3InstanceEnvironment env; fmi3LogMessageCallback log; char name[64]; double time;
                 unsigned char data[DATA_SIZE]; } Model;
static void say(Model *m, fmi3Status st, const char *msg) { if (m->log) m->log(m->env, st, "logAll", msg); }
static fmi3Status access3(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, void *values, size_t nv,
                          int access, int set, size_t *sizes) {
    Model *m = c;
    size_t k = 0;
    for (size_t i = 0; i < nvr; ++i) {
        if (vr[i] < 1 || vr[i] > N_VARS || !ACCESS_OK(access, VARS[vr[i] - 1].type)) {
            say(m, fmi3Error, "unknown value reference or wrong type");
            return fmi3Error;
        }
        const VarInfo *v = &VARS[vr[i] - 1];
        if (k + v->size > nv) { say(m, fmi3Error, "too few values"); return fmi3Error; }
        for (size_t j = 0; j < v->size; ++j, ++k) {
            unsigned char *p = m->data + v->offset + j * v->elem;
            if (v->type == T_String) {
                if (set) { free(*(char **)p); *(char **)p = strdup(((fmi3String *)values)[k]); }
                else ((fmi3String *)values)[k] = *(char **)p;
            } else if (v->type == T_Binary) {
                Bin *b = (Bin *)p;
                if (set) {
                    uint8_t *copy = malloc(sizes[k] + 1);
                    memcpy(copy, ((const fmi3Binary *)values)[k], sizes[k]);
                    if (b->owned) free((void *)b->p);
                    b->p = copy; b->n = sizes[k]; b->owned = 1;
                } else { ((fmi3Binary *)values)[k] = b->p; sizes[k] = b->n; }
            } else if (set) memcpy(p, (char *)values + k * v->elem, v->elem);
            else memcpy((char *)values + k * v->elem, p, v->elem);
        }
    }
    if (k != nv) { say(m, fmi3Error, "wrong number of values"); return fmi3Error; }
    if (set) calc(m);
    return fmi3OK;
}
#define ACCESSORS(T, CT) \
    fmi3Status fmi3Set##T(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const CT v[], size_t nv) { \
        return access3(c, vr, n, (void *)v, nv, T_##T, 1, NULL); } \
    fmi3Status fmi3Get##T(fmi3Instance c, const fmi3ValueReference vr[], size_t n, CT v[], size_t nv) { \
        return access3(c, vr, n, v, nv, T_##T, 0, NULL); }
ACCESSORS(Float64, fmi3Float64) ACCESSORS(Float32, fmi3Float32) ACCESSORS(Int8, fmi3Int8)
ACCESSORS(UInt8, fmi3UInt8) ACCESSORS(Int16, fmi3Int16) ACCESSORS(UInt16, fmi3UInt16) ACCESSORS(Int32, fmi3Int32)
ACCESSORS(UInt32, fmi3UInt32) ACCESSORS(Int64, fmi3Int64) ACCESSORS(UInt64, fmi3UInt64)
ACCESSORS(Boolean, fmi3Boolean) ACCESSORS(String, fmi3String)
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const size_t sizes[],
                         const fmi3Binary v[], size_t nv) {
    return access3(c, vr, n, (void *)v, nv, T_Binary, 1, (size_t *)sizes); }
fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t n, size_t sizes[], fmi3Binary v[],
                         size_t nv) { return access3(c, vr, n, v, nv, T_Binary, 0, sizes); }
const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cat[]) { return fmi3OK; }
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String location, fmi3Boolean vis,
        fmi3Boolean logging, fmi3Boolean event_mode, fmi3Boolean early, const fmi3ValueReference req[], size_t nreq,
        fmi3InstanceEnvironment env, fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback upd) {
    if (strcmp(token, TOKEN) != 0) return NULL;
    Model *m = calloc(1, sizeof(Model));
    m->env = env; m->log = log;
    snprintf(m->name, sizeof m->name, "%s", name);
    init_start(m);
    calc(m);
    return m;
}
void fmi3FreeInstance(fmi3Instance c) { free_strings(c); free(c); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tol, fmi3Float64 t, fmi3Float64 t0,
                                       fmi3Boolean stop, fmi3Float64 t1) { ((Model *)c)->time = t0; return fmi3OK; }
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { init_model(c); calc(c); return fmi3OK; }
fmi3Status fmi3EnterStepMode(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean no_prior, fmi3Boolean *event,
                      fmi3Boolean *terminate, fmi3Boolean *early, fmi3Float64 *last) {
    Model *m = c;
    *event = false; *terminate = false; *early = false;
    if (step(m, t, h) == REJECT) {
        say(m, fmi3OK, "returning early: step rejected");
        *early = true; *terminate = true; *last = t;
        return fmi3OK;
    }
    m->time = t + h;
    *last = m->time;
    calc(m);
    return fmi3OK;
}
"""


def build(out_dir: str | Path, ident: str, version: int, variables: list[Var], *, calc: str = "", step: str = "",
          init: str = "", cs_attrs: str = 'canHandleVariableCommunicationStepSize="true"',
          types_xml: str = "") -> Path:
    """Build the FMU ``<out_dir>/<ident>.fmu`` (see the module docstring)."""
    from quadturn.fmu.build import fmi_headers_dir

    out = Path(out_dir)
    work = out / f"{ident}_src"
    work.mkdir(parents=True, exist_ok=True)
    token = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"quadturn-test/{ident}/{version}")) + "}"
    ctypes_ = C_TYPES[version]
    order = list(_ACCESS[version])
    codes = {t: i for i, t in enumerate([*order, "Enumeration"])}
    infos, offset, macros, starts, strings = [], 0, [], [], []
    for v in variables:
        ct = ctypes_[v.type]
        elem = 32 if v.type == "Binary" else 8  # room for sizeof(Bin) or any scalar
        infos.append(f"{{T_{v.type}, {offset}, {v.size}, sizeof({ct})}}")
        macros.append(f"#define V_{v.name} (({ct} *)(m->data + {offset}))")
        vals = v.start if isinstance(v.start, list) else [v.start] * v.size
        for j, x in enumerate(vals):
            if v.type == "String" and v.causality == "output":  # calc points it at a string it owns
                starts.append(f'    V_{v.name}[{j}] = (char *)"";')
            elif v.type == "String":
                strings.append(f"((char **)(m->data + {offset}))[{j}]")
                starts.append(f"    V_{v.name}[{j}] = strdup({_c_value(v, x if x is not None else '')});")
            elif v.type == "Binary":
                strings.append(None)
                starts.append(f"    {{ Bin b = {_c_value(v, x or '')}; V_{v.name}[{j}] = b; }}")
            elif x is not None:
                starts.append(f"    V_{v.name}[{j}] = {_c_value(v, x)};")
        offset += elem * v.size
    type_enum = "enum { " + ", ".join(f"T_{t} = {i}" for t, i in codes.items()) + " };"
    access = " || ".join(f"(a == T_{acc} && (t == " + " || t == ".join(f"T_{x}" for x in kinds) + "))"
                         for acc, kinds in _ACCESS[version].items())
    frees = "\n".join(f"    free({s});" for s in strings if s) + "\n" + "\n".join(
        f"    for (size_t j = 0; j < {v.size}; ++j) if (V_{v.name}[j].owned) free((void *)V_{v.name}[j].p);"
        for v in variables if v.type == "Binary")
    body = _FMI2 if version == 2 else _FMI3
    if version == 2:
        body = body.replace("A_REAL 0", "A_REAL T_Real").replace("A_INTEGER 1", "A_INTEGER T_Integer") \
            .replace("A_BOOLEAN 2", "A_BOOLEAN T_Boolean").replace("A_STRING 3", "A_STRING T_String")
    header = '#include "fmi2Functions.h"' if version == 2 else '#include "fmi3Functions.h"'
    model_struct = body.split("static void say")[0].split("\n", 2)[2]
    rest = "static void say" + body.split("static void say", 1)[1]
    source = "\n".join([
        _COMMON, header, type_enum, f'#define TOKEN "{token}"', f"#define N_VARS {len(variables)}",
        f"#define DATA_SIZE {max(offset, 8)}", f"#define ACCESS_OK(a, t) ({access})",
        f"static const VarInfo VARS[] = {{{', '.join(infos)}}};", model_struct, *macros,
        "static void init_start(Model *m) {\n" + "\n".join(starts) + "\n}",
        "static void free_strings(Model *m) {\n" + frees + "\n}",
        f"static void init_model(Model *m) {{\n{init}\n}}",
        f"static void calc(Model *m) {{\n{calc}\n}}",
        f"static int step(Model *m, double t, double h) {{\n{step}\n    return 0;\n}}", rest])
    (work / "model.c").write_text(source)
    header_text = (Path(fmi_headers_dir()) / f"fmi{version}Functions.h").read_text()
    defined = set(re.findall(rf"\b(fmi{version}\w+)\s*\(", rest))
    defined |= {f"fmi3{op}{t}" for t in _ACCESS[3] for op in ("Set", "Get")} if version == 3 else set()
    names = [n for n in re.findall(rf"FMI{version}_Export\s+fmi{version}\w+TYPE\s+(fmi{version}\w+);",
                                   header_text) if n not in defined]
    (work / "stubs.c").write_text("".join(f"int {n}(void) {{ return 3; }}\n" for n in names))
    platform = "linux64" if version == 2 else "x86_64-linux"
    lib = work / f"{ident}.so"
    res = subprocess.run(["gcc", "-std=c99", "-O1", "-shared", "-fPIC", "-Wall", "-Wno-unused-function",
                    "-Wno-unused-parameter", f"-I{fmi_headers_dir()}", "-o", str(lib), str(work / "model.c"),
                    str(work / "stubs.c"), "-lm"], capture_output=True, text=True)
    if res.returncode:
        raise RuntimeError(f"gcc failed on {work / 'model.c'}:\n{res.stderr}")
    fmu = out / f"{ident}.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", _xml(version, ident, token, variables, cs_attrs, types_xml))
        z.write(lib, f"binaries/{platform}/{ident}.so")
    return fmu
