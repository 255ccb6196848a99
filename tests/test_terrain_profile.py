"""Stepped bump profile of the paper terrain (``bump_steps``), read back from the built DART geometry."""

import math

import numpy as np
import pytest
from test_terrain import dart_boxes

from quadturn.plant import Terrain, TerrainSpec
from quadturn.plant.terrain import PAPER_BUMP_HEIGHTS


def test_stepped_bumps_have_the_stated_heights_and_even_steps():
    n, run = 4, 0.03
    t = Terrain(TerrainSpec.paper(radius=1.5, direction=1, bump_steps=n, bump_run=run))
    bumps = [b for b in dart_boxes(t) if b[0] != "ground"]
    assert len(bumps) == 4 * n
    by_site: dict[tuple[float, float], list] = {}
    for _, c, size, yaw, _ in bumps:
        assert c[2] - size[2] / 2 == pytest.approx(0.0, abs=1e-12)  # every layer stands on the ground
        by_site.setdefault((round(c[0], 9), round(c[1], 9)), []).append((size, yaw))
    assert len(by_site) == 4
    tops = {}
    for site, layers in by_site.items():
        layers.sort(key=lambda lay: -lay[0][2])
        h = layers[0][0][2]
        tops[site] = h
        np.testing.assert_allclose([lay[0][2] for lay in layers], [h * k / n for k in range(n, 0, -1)], atol=1e-12)
        np.testing.assert_allclose(layers[0][0][:2], [0.4, 0.7], atol=1e-12)  # the top keeps the stated footprint
        for upper, lower in zip(layers, layers[1:], strict=False):
            np.testing.assert_allclose(lower[0][:2] - upper[0][:2], [2 * run, 2 * run], atol=1e-12)
            assert lower[1] == pytest.approx(upper[1])
    assert sorted(tops.values()) == pytest.approx(sorted(PAPER_BUMP_HEIGHTS))
    # a point on the lowest ring only (outside the next layer's footprint along the path) has the lowest step
    (x, y), h = next(iter(tops.items()))
    yaw = by_site[(x, y)][0][1]
    d = 0.2 + (n - 2) * run + 0.5 * run  # between the second-lowest layer's edge and the lowest one's, along the path
    assert t.height_at(x + d * math.cos(yaw), y + d * math.sin(yaw)) == pytest.approx(h / n)
    assert t.height_at(x, y) == pytest.approx(h)


def test_default_profile_is_one_box_per_bump():
    assert TerrainSpec.paper().boxes() == TerrainSpec.paper(bump_steps=1).boxes()
    assert len(TerrainSpec.paper().boxes()) == 4


@pytest.mark.parametrize("bad", [{"bump_steps": 0}, {"bump_steps": 2.5}, {"bump_run": -0.01}])
def test_bad_profile_fields_are_named(bad):
    field = next(iter(bad))
    with pytest.raises(ValueError, match=field):
        TerrainSpec.from_dict({"kind": "paper", **bad})
