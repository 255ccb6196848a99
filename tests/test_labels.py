"""Labels a person reads (quadturn.labels): every terrain kind and field, robot and override type in words and
units; the shipped sweeps' runs all labelled without a raw fallback, and told apart; compare labels from what
differs between the scenarios."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from quadturn import labels, models, scenario
from quadturn.cli import compare_labels
from quadturn.plant.terrain import TerrainSpec
from quadturn.sweep.results import run_label
from quadturn.sweep.spec import load_sweep

ROOT = Path(__file__).resolve().parents[1]
P = labels.CTRL


def test_the_issues_examples():
    smoke = {"kind": "random", "seed": 5, "max_height": 0.03, "density": 4.0}
    assert labels.label({"terrain": smoke}) == "random, seed 5, bumps ≤ 3 cm, 4 boxes/m²"
    assert labels.label({"terrain": {"kind": "flat"}}) == "flat"
    assert labels.label({P + "radius": 1.5, P + "turn_dir": 1}) == "r = 1.5 m left"
    assert labels.label({P + "radius": 1.5}, {"fmus": {"ctrl": {"parameters": {"turn_dir": -1}}}}) == "r = 1.5 m right"


@pytest.mark.parametrize("kind", ["flat", "paper", "random"])
def test_every_terrain_kind_and_field_has_words(kind):
    spec = TerrainSpec(kind=kind)
    for f in dataclasses.fields(TerrainSpec):
        if not f.init or f.name == "kind":
            continue
        value = getattr(spec, f.name)
        text = labels.label({"terrain": {"kind": kind, f.name: value}})
        head, words = text.split(", ", 1)
        assert head == {"flat": "flat", "paper": "paper terrain (Fig. 17)", "random": "random"}[kind]
        assert f"{f.name} = " not in words, words  # words, not the raw fallback
        assert labels.label({f"terrain.{f.name}": value}) == words  # the same words for the field alone
    assert labels.label({"terrain": {"kind": "paper", "radius": 2.0, "direction": -1, "bump_steps": 3,
                                     "bump_run": 0.03, "first_angle": 0.7853981633974483}}) == \
        "paper terrain (Fig. 17), around r = 2 m, right turn, 3 steps, 3 cm per step, first bump at 45°"
    assert labels.label({"terrain": {"kind": "random", "extent": 6, "friction": 0.6, "friction_static": 0.9,
                                     "contact_solver": "nsgs"}}) == \
        "random, 12 m square, μ = 0.6, μ static = 0.9, NSGS contacts"


def test_robots_and_their_options():
    for name in models.names():
        assert labels.label({"robot.model": name}) == f"robot {name}"
    assert labels.label({"robot.model": "../robots/my_dog.urdf"}) == "robot my_dog.urdf"
    assert labels.label({"robot.actuator": {}}) == "ideal motor"
    assert labels.label({"robot.actuator": {"no_load_speed": 21.0, "lag": 0.01, "delay": 2}}) == \
        "motor: 21 rad/s no-load, lag 10 ms, dead time 2 steps"
    assert labels.label({"robot.detector": "fcl", "robot.fall_height": 0.1}) == \
        "fcl collision detector, falls below 0.1 m"


def test_override_types():
    assert labels.label({P + "mode": 0}) == "fixed impedance (mode 0)"
    assert labels.label({P + "comp_enable": 0, P + "stride": 0.2, P + "imp_K": 8000.0}) == \
        "compensation off, stride = 0.2 m, imp_K = 8000 N/m"  # units from the controller's variables
    assert labels.label({"events[0].duration": 0.25, "events[0].force": [0, -200, 0]}) == \
        "push 200 N toward 270° for 0.25 s (50 N s)"
    assert labels.label({"events": [{"time": 30, "target": "ctrl.radius", "action": "set", "value": 2.0}]}) == \
        "at 30 s: ctrl.radius = 2"
    assert labels.label({"sensors": []}) == "exact sensors"
    assert labels.label({"sensors": [{"connection": "ctrl.rpy", "kind": "noise", "value": 0.004},
                                     {"connection": "ctrl.q", "kind": "delay", "value": 1},
                                     {"connection": "ctrl.dq", "kind": "delay", "value": 1}]}) == \
        "sensors: noise rpy 0.004; delay 1 step on 2 inputs"
    assert labels.label({"seed": 3, "terrain.seed": 4, "duration": 20, "steps.plant": 0.0005}) == \
        "seed 3, seed 4, 20 s run, plant step 0.5 ms"
    assert labels.label({"outputs.signals": ["plant.pos"]}) == 'outputs.signals = ["plant.pos"]'  # the fallback
    assert labels.label({}) == "base"
    assert labels.label({"terrain": '{"kind": "flat"}'}) == "flat"  # a CSV cell's JSON


@pytest.mark.parametrize("name", ["smoke", "robustness", "sensing", "envelope", "envelope_tuning", "turning_table",
                                  "robots_envelope", "robots_tuning", "robots_paper"])
def test_the_shipped_sweeps_runs_are_labelled_in_words_and_told_apart(name):
    sweep = load_sweep(ROOT / "scenarios" / "sweeps" / f"{name}.yaml", limit=300)
    got = [run_label(sweep, run) for run in sweep.runs]
    assert len(set(got)) == len(got), "two runs with one label"
    for text in got:
        assert " = [" not in text and " = {" not in text and "fmus." not in text, text


def test_compare_labels_say_what_differs():
    paper = [scenario.load(ROOT / "scenarios" / f"paper_{m}.yaml") for m in
             ("fixed_impedance", "variable_impedance", "proposed")]
    assert compare_labels(paper) == ["fixed impedance (mode 0)", "variable impedance (mode 1)", "proposed (mode 2)"]
    flat = scenario.load(ROOT / "scenarios" / "flat_turn.yaml")
    assert compare_labels([paper[2], flat]) == ["paper terrain (Fig. 17), around r = 1.5 m, left turn", "flat"]
    assert compare_labels([flat, flat]) == ["", ""]
