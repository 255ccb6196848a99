"""MkDocs hooks (mkdocs.yml ``hooks:``): the reference pages generated at build time from the sources that decide
them, so that they cannot go stale: the CLI from its argparse parser, the scenario and sweep schemas from
:mod:`quadturn.schema`, the controller FMU's variables from its modelDescription.xml, the exit codes from the CLI."""

from __future__ import annotations

import argparse
import json
import re
import zipfile

from mkdocs.structure.files import File

GENERATED = {
    "reference/cli.md": "cli_page",
    "reference/scenario.md": "scenario_page",
    "reference/sweep.md": "sweep_page",
    "reference/fmu-variables.md": "fmu_variables_page",
    "reference/exit-codes.md": "exit_codes_page",
}
NOTE = "<!-- generated at build time by scripts/docs_hooks.py: edit the source it names, not this page -->\n\n"


def on_files(files, config):
    for uri, fn in GENERATED.items():
        if files.get_file_from_path(uri) is None:
            files.append(File.generated(config, uri, content=NOTE + globals()[fn]()))
    return files


def _subparsers(parser: argparse.ArgumentParser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.items()


def cli_page() -> str:
    from quadturn.cli import build_parser

    parser = build_parser()
    out = ["# Command line\n", "Generated from `quadturn.cli.build_parser()`: every command's `--help`.\n",
           "```text", parser.format_help().rstrip(), "```\n"]

    def walk(p: argparse.ArgumentParser, words: list[str], depth: int) -> None:
        for name, sub in _subparsers(p):
            cmd = [*words, name]
            out.extend([f"{'#' * depth} `quadturn {' '.join(cmd)}`\n", "```text", sub.format_help().rstrip(),
                        "```\n"])
            walk(sub, cmd, depth + 1)

    walk(parser, [], 2)
    return "\n".join(out)


def _type(prop: dict, defs: dict) -> str:
    if "$ref" in prop:
        return f"[{prop['$ref'].rsplit('/', 1)[-1]}](#{prop['$ref'].rsplit('/', 1)[-1].lower()})"
    if "enum" in prop:
        return " \\| ".join(f"`{json.dumps(v)}`" for v in prop["enum"])
    if "anyOf" in prop or "oneOf" in prop:
        return " or ".join(_type(p, defs) for p in prop.get("anyOf", prop.get("oneOf")))
    if "allOf" in prop:
        return " and ".join(_type(p, defs) for p in prop["allOf"])
    t = prop.get("type", "any")
    if t == "array":
        items = prop.get("items", {})
        n = ""
        if prop.get("minItems") is not None and prop.get("minItems") == prop.get("maxItems"):
            n = f" of {prop['minItems']}"
        return f"list{n} of {_type(items, defs)}" if items else "list"
    if t == "object" and "additionalProperties" in prop and isinstance(prop["additionalProperties"], dict):
        return f"mapping of {_type(prop['additionalProperties'], defs)}"
    return "null" if t == "null" else t if t != "object" else "mapping"


def _bounds(prop: dict) -> str:
    parts = []
    for key, sign in (("minimum", ">="), ("exclusiveMinimum", ">"), ("maximum", "<="), ("exclusiveMaximum", "<")):
        if key in prop:
            parts.append(f"{sign} {prop[key]:g}")
    for key, what in (("minLength", "length >="), ("maxLength", "length <=")):
        if key in prop:
            parts.append(f"{what} {prop[key]}")
    return ", ".join(parts)


def _cell(text: str) -> str:
    """One table cell: one line, Sphinx roles (``:class:`x```) as plain code, pipes escaped."""
    text = re.sub(r":[a-z]+:`~?([^`]+)`", r"`\1`", str(text))
    return " ".join(text.split()).replace("|", "\\|")


def _table(title: str, node: dict, defs: dict, level: int) -> list[str]:
    out = [f"{'#' * level} {title}\n"]
    if node.get("description"):
        out.append(_cell(node["description"]) + "\n")
    out.extend(["| field | type | default | bounds | meaning |", "|---|---|---|---|---|"])
    nested = []
    for name, prop in node.get("properties", {}).items():
        default = f"`{json.dumps(prop['default'])}`" if "default" in prop else ""
        if "default" not in prop and name in node.get("required", []):
            default = "required"
        out.append(f"| `{name}` | {_type(prop, defs)} | {default} | {_bounds(prop)} | "
                   f"{_cell(prop.get('description', ''))} |")
        if "properties" in prop and prop["properties"]:
            nested.append((name, prop))
    out.append("")
    for name, prop in nested:
        out.extend(_table(f"`{title.strip('`')}.{name}`" if level > 2 else f"`{name}`", prop, defs, level + 1))
    return out


def _schema_page(title: str, schema: dict, intro: str) -> str:
    defs = schema.get("$defs", {})
    out = [f"# {title}\n", intro + "\n"]
    out.extend(_table("Top level", schema, defs, 2))
    for name, d in defs.items():
        out.extend(_table(name, d, defs, 2))
    return "\n".join(out)


def scenario_page() -> str:
    from quadturn.schema import scenario_schema

    return _schema_page("Scenario files", scenario_schema(),
                        "Generated from `quadturn schema` (the pydantic models of `quadturn.scenario`, "
                        "`quadturn.plant.TerrainSpec` and the controller's variables table). Units are in each "
                        "field's meaning (s, m, rad, N). The CLI checks more than a schema can say (relations "
                        "between fields, per-robot ranges, the recording's size).")


def sweep_page() -> str:
    from quadturn.schema import sweep_schema

    return _schema_page("Sweep files", sweep_schema(),
                        "Generated from `quadturn schema --sweep` (the pydantic models of `quadturn.sweep.spec`).")


def fmu_variables_page() -> str:
    from lxml import etree

    from quadturn.fmu.controller_fmu import controller_fmu

    with zipfile.ZipFile(controller_fmu()) as z:
        root = etree.fromstring(z.read("modelDescription.xml"))
    out = ["# The controller FMU's variables\n",
           f"Generated from the modelDescription.xml of the default robot's FMI {root.get('fmiVersion')} "
           f"Co-Simulation FMU (`quadturn fmu build`; model `{root.get('modelName')}`). Vectors are "
           "scalars `name[1]` ... `name[n]`, shown once here with their size.\n"]
    rows: dict[str, list] = {}
    for sv in root.iter("ScalarVariable"):
        base = sv.get("name").split("[", 1)[0]
        value = sv[0]
        desc = sv.get("description", "")
        if "[" in sv.get("name"):
            desc = desc.rsplit(" [", 1)[0]
        if base in rows:
            rows[base][1] += 1
            continue
        rows[base] = [sv.get("causality"), 1, value.tag, value.get("unit", ""), value.get("min", ""),
                      value.get("max", ""), value.get("start", ""), desc]
    for causality in ("input", "parameter", "output"):
        out.extend([f"## {causality.capitalize()}s\n", "| name | size | type | unit | min | max | start | meaning |",
                    "|---|---|---|---|---|---|---|---|"])
        for name, (c, n, typ, unit, lo, hi, start, desc) in rows.items():
            if c == causality:
                out.append(f"| `{name}` | {n} | {typ} | {_cell(unit)} | {lo} | {hi} | {start if n == 1 else ''} "
                           f"| {_cell(desc)} |")
        out.append("")
    return "\n".join(out)


def exit_codes_page() -> str:
    from quadturn import cli

    meaning = {
        cli.EXIT_OK: "success: the run, sweep or command did what was asked (a robot that fell is a result: its "
                     "status is in summary.json)",
        cli.EXIT_INTERNAL: "internal failure: a bug in quadturn (`--debug` shows the traceback)",
        cli.EXIT_INPUT: "bad input: a scenario, sweep, URDF, FMU or output path that cannot be used; one line on "
                        "stderr names the file, the field and what was expected; nothing half-written",
        cli.EXIT_INTERRUPTED: "interrupted (SIGINT or SIGTERM): what was complete is kept, nothing half-written",
        cli.EXIT_BROKEN_PIPE: "stdout's reader left (e.g. `| head -1`): the output files are written",
    }
    out = ["# Exit codes\n", "Generated from the `EXIT_*` constants of `quadturn.cli`.\n", "| code | meaning |",
           "|---:|---|"]
    out.extend(f"| {code} | {text} |" for code, text in meaning.items())
    return "\n".join(out) + "\n"
