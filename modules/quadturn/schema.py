"""JSON Schemas of scenario and sweep files, for editors (yaml-language-server, VS Code) and the reference docs.

Generated from the sources that decide what the CLI accepts, so they cannot drift from it: the pydantic models of
:mod:`quadturn.scenario` and :mod:`quadturn.sweep.spec` (field docstrings become descriptions), the fields of
:class:`quadturn.plant.TerrainSpec` for ``terrain`` (through pydantic too) and the controller's variables table for
``fmus.ctrl.parameters`` (type, unit, range, default of the default robot). The CLI checks more than a schema can
say (relations between fields, value ranges per robot, the recording's size): a file the schema refuses the CLI
refuses too, not always the other way round.
"""

from __future__ import annotations

import math
from typing import Any

SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


def terrain_schema() -> dict[str, Any]:
    """``terrain``: the fields of :class:`~quadturn.plant.TerrainSpec` (lengths in m), ``kind`` one of its kinds."""
    from pydantic import TypeAdapter

    from quadturn.plant import terrain

    schema = TypeAdapter(terrain.TerrainSpec).json_schema()
    props = {name: {k: v for k, v in prop.items() if k != "title"} for name, prop in schema["properties"].items()
             if not name.startswith("_")}
    props["kind"]["enum"] = list(terrain.KINDS)
    props["contact_solver"]["enum"] = list(terrain.CONTACT_SOLVERS)
    return {"type": "object", "title": "Terrain", "additionalProperties": False, "properties": props,
            "description": "The ground (fields of quadturn.plant.TerrainSpec; lengths in m)."}


def ctrl_parameters_schema() -> dict[str, Any]:
    """``fmus.ctrl.parameters``: every controller parameter of the variables table with its unit, range and the
    default robot's default (another robot's defaults are scaled from its description: ``quadturn robot show``)."""
    from quadturn.controller.variables import PARAMETERS

    props: dict[str, Any] = {}
    for v in PARAMETERS:
        item: dict[str, Any] = {"type": "number" if v.type == "Real" else "integer"}
        if math.isfinite(v.min):
            item["minimum"] = v.min
        if math.isfinite(v.max):
            item["maximum"] = v.max
        unit = f" [{v.unit}]" if v.unit else ""
        if v.size == 1:
            prop = {**item, "default": v.starts[0], "description": f"{v.description}{unit}"}
        else:
            prop = {"anyOf": [item, {"type": "array", "items": item, "minItems": v.size, "maxItems": v.size}],
                    "default": list(v.starts),
                    "description": f"{v.description}{unit}; one value for all {v.size} elements or a list of "
                                   f"{v.size}"}
        props[v.name] = prop
    return {"type": "object", "additionalProperties": False, "properties": props,
            "description": "The controller's parameters by name (unit in brackets); defaults of the default robot."}


def scenario_schema() -> dict[str, Any]:
    """The JSON Schema of a scenario file (as written: ``base`` allowed, ``duration`` required without it)."""
    from quadturn.scenario import CTRL, Scenario

    schema = Scenario.model_json_schema(by_alias=True)
    props = schema["properties"]
    for internal in ("name", "file"):
        props.pop(internal, None)
    schema["required"] = [r for r in schema.get("required", []) if r != "duration"]
    schema["anyOf"] = [{"required": ["duration"]}, {"required": ["base"]}]
    props["base"] = {"type": "string", "description": "A scenario file deep-merged under this one (this file wins; "
                     "lists are replaced): relative to this file, or a shipped scenario's file name."}
    props["terrain"] = terrain_schema()
    rel = schema["$defs"]["Relative"]["properties"]["terrain"]
    robot_units = terrain_schema()
    robot_units["title"] = "Terrain in robot units"
    robot_units["description"] = rel["description"]
    robot_units["properties"]["bump_height"] = {
        "type": "number", "exclusiveMinimum": 0,
        "description": "paper: the tallest bump in stance heights (sets bump_scale; the others in the paper's "
                       "proportions)"}
    rel["anyOf"] = [robot_units, {"type": "null"}]
    fmu_ref = props["fmus"]["additionalProperties"]
    ctrl = {"allOf": [fmu_ref], "properties": {"parameters": ctrl_parameters_schema()},
            "description": "The controller FMU (path null: the built controller of the scenario's robot)."}
    props["fmus"]["properties"] = {CTRL: ctrl}
    schema["$schema"] = SCHEMA_DIALECT
    schema["title"] = "quadturn scenario"
    schema["description"] = ("A quadturn scenario file: one mapping; every field but duration has a default "
                             "(duration may come from the base).")
    return schema


def sweep_schema() -> dict[str, Any]:
    """The JSON Schema of a sweep file."""
    from quadturn.sweep.spec import SweepFile

    schema = SweepFile.model_json_schema(by_alias=True)
    schema["$schema"] = SCHEMA_DIALECT
    schema["title"] = "quadturn sweep"
    schema["description"] = "A quadturn sweep file: a base scenario and the runs made of it."
    return schema
