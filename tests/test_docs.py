"""The documentation site: `mkdocs build --strict` passes (every page in the nav exists, every link resolves) and
the generated reference pages hold what their sources hold."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from quadturn import schema
from quadturn.cli import build_parser
from quadturn.controller.step import TABLE

ROOT = Path(__file__).resolve().parents[1]
MKDOCS = Path(sys.executable).parent / "mkdocs"
pytestmark = pytest.mark.skipif(not (ROOT / "mkdocs.yml").is_file(), reason="needs the checkout (mkdocs.yml)")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    r = subprocess.run([str(MKDOCS), "build", "--strict", "--quiet", "-f", str(ROOT / "mkdocs.yml"), "-d", str(out)],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-4000:]
    return out


def _text(site: Path, page: str) -> str:
    html = (site / page / "index.html").read_text()
    return re.sub(r"<[^>]+>", " ", html)


def test_every_command_has_its_help_in_the_cli_reference(site):
    page = _text(site, "reference/cli")
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, p in sub.choices.items():
        assert f"quadturn {name}" in page
        for action in p._actions:
            for opt in action.option_strings:
                assert opt in page, (name, opt)


def test_every_scenario_and_sweep_field_is_in_the_schema_reference(site):
    for page, s in (("reference/scenario", schema.scenario_schema()), ("reference/sweep", schema.sweep_schema())):
        text = _text(site, page)
        names = set(s["properties"]) | {n for d in s.get("$defs", {}).values() for n in d.get("properties", {})}
        names |= set(s["properties"].get("terrain", {}).get("properties", {}))
        missing = [n for n in names if n not in text]
        assert not missing, (page, missing)


def test_every_fmu_variable_is_in_the_variables_reference(site):
    text = _text(site, "reference/fmu-variables")
    for v in TABLE.variables:
        assert v.name in text, v.name
        if v.unit:
            assert v.unit in text, (v.name, v.unit)


def test_exit_codes_page_lists_the_cli_codes(site):
    text = _text(site, "reference/exit-codes")
    for code in (0, 1, 2, 130, 141):
        assert re.search(rf"\b{code}\b", text), code
