"""The shipped tuning: stated once in scenarios/_base.yaml and equal to the FMU's defaults."""

from pathlib import Path

import pytest
import yaml

from quadturn.controller import params

BASE = Path(__file__).resolve().parents[1] / "scenarios" / "_base.yaml"


def test_base_scenario_tuning_equals_controller_defaults():
    tuned = yaml.safe_load(BASE.read_text())["fmus"]["ctrl"]["parameters"]
    defaults = params.defaults()
    for name, value in tuned.items():
        expected = defaults[name]
        if isinstance(expected, tuple):
            assert tuple(float(v) for v in value) == pytest.approx(expected, abs=0), name
        else:
            assert float(value) == expected, name
