"""The envelope summary of a sweep (quadturn.sweep.results.envelope): cells, percentiles, the comp-off pairing."""

import json

import numpy as np
import pandas as pd
import pytest

from quadturn.sweep import results

P = "fmus.ctrl.parameters."


def _rows():
    rows = []
    for seed, (on, off) in enumerate([(1.0, 3.0), (-2.0, 1.0), (0.5, -4.0)]):
        terrain = json.dumps({"kind": "random", "max_height": 0.03, "seed": seed})
        for comp, err in ((1, on), (0, off)):
            rows.append({P + "radius": 3.0, P + "turn_dir": -1, P + "stride": 0.1, "terrain": terrain,
                         P + "comp_enable": comp, "status": "completed", "turn_radius_error_pct": err})
    rows.append({P + "radius": 3.0, P + "turn_dir": -1, P + "stride": 0.1, "terrain": json.dumps({"kind": "flat"}),
                 P + "comp_enable": 1, "status": "fell", "turn_radius_error_pct": 0.1})
    return pd.DataFrame(rows)


def test_envelope_cells_percentiles_and_comp_off_pairing():
    env = results.envelope(_rows())
    assert list(env["bumps"]) == ["flat", "3 cm"]
    flat, bumps = env.iloc[0], env.iloc[1]
    assert (flat["runs"], flat["completed"], flat["p50"]) == (1, 0, 100.0)  # a fall counts as 100 %
    assert np.isnan(flat["vs_off"])  # no comp-off run to pair with
    assert (bumps["runs"], bumps["completed"]) == (3, 3)
    assert bumps["p50"] == pytest.approx(1.0) and bumps["p90"] == pytest.approx(np.percentile([1, 2, 0.5], 90))
    assert bumps["off_p50"] == pytest.approx(3.0)
    assert bumps["vs_off"] == pytest.approx(np.median([1 - 3, 2 - 1, 0.5 - 4]))
    md = results.envelope_markdown(results.envelope(_rows(), ("radius", "bumps")))
    assert md.splitlines()[0].startswith("| r (m) | terrain | runs |") and "| 3 | 3 cm | 3 | 3 | 1.00 / " in md
