"""The recorder's blocks (issue 30): with blocks of a few rows, most of them moved to the scratch file during the
run, a run's timeseries.csv, summary and rows are the bytes of the one-block path (every row in memory, as before
streaming), on both backends, with an event on a block's first row; a checkpoint taken mid-block resumes byte for
byte into blocks of another size."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quadturn import scenario
from quadturn.master import Execution, observer
from quadturn.master.checkpoint import Checkpoint
from quadturn.master.outputs import summary

SETS = ["duration=1.5", "outputs.interval=0.005",
        "events=[{time: 0.035, target: plant, action: push, force: [0, 40, 0], duration: 0.05}]"]
"""300 rows; the push at row 7, the first row of the second block of 7."""


def _run(monkeypatch, block: int, native: bool, checkpoints: list | None = None, **kw):
    monkeypatch.setattr(observer, "CHUNK_ROWS", block)
    sc = scenario.load(scenario.find("straight_trot"), SETS)
    return Execution(sc, native=native, **kw).run(on_checkpoint=checkpoints.append if checkpoints is not None
                                                  else None)


def _files(res, folder) -> tuple[bytes, dict]:
    folder.mkdir()
    res.recorder.write_csv(folder / "timeseries.csv")
    s = summary(res)
    for k in ("wall_time_s", "real_time_factor"):
        s.pop(k)
    return (folder / "timeseries.csv").read_bytes(), s


@pytest.mark.parametrize("native", [True, False], ids=["native", "python"])
def test_blocks_give_the_bytes_of_one_block(monkeypatch, tmp_path, native):
    ref = _run(monkeypatch, 10**6, native)
    assert ref.recorder.flushed == 0 and ref.recorder.rows == 300
    res = _run(monkeypatch, 7, native)
    rec = res.recorder
    assert rec.data.shape[0] == 7 and rec.flushed == 294 and rec.rows == 300  # 42 blocks in the file
    assert rec.table().tobytes() == ref.recorder.table().tobytes()
    for j, c in enumerate(rec.columns):
        assert rec.view()[c.name].tobytes() == ref.recorder.table()[:, j].tobytes()
    csv, s = _files(res, tmp_path / "blocks")
    ref_csv, ref_s = _files(ref, tmp_path / "one")
    assert csv == ref_csv and csv.count(b"\n") == 301
    assert json.dumps(s) == json.dumps(ref_s)
    pushed = ref.recorder.table()[7:, 1:]  # the push shows from row 7 on (against a run without it)
    monkeypatch.setattr(observer, "CHUNK_ROWS", 10**6)
    calm = Execution(scenario.load(scenario.find("straight_trot"), SETS[:2]), native=native).run()
    assert np.array_equal(calm.recorder.table()[:7], ref.recorder.table()[:7])
    assert not np.array_equal(calm.recorder.table()[7:, 1:], pushed)


@pytest.mark.parametrize("native", [True, False], ids=["native", "python"])
def test_checkpoint_mid_block_resumes_byte_for_byte(monkeypatch, native):
    got: list = []
    full = _run(monkeypatch, 7, native, got, checkpoint_at=[0.5])
    ck = Checkpoint.from_bytes(got[0].to_bytes(), "mem.ckpt")
    rows = ck.sections["recorder/rows"]
    assert rows.shape[0] == 100 and rows.tobytes() == full.recorder.table()[:100].tobytes()  # 14 blocks + 2 rows
    for block in (7, 5, 10**6):
        monkeypatch.setattr(observer, "CHUNK_ROWS", block)
        res = Execution(ck.scenario(), native=native, resume=ck).run()
        assert res.recorder.table().tobytes() == full.recorder.table().tobytes(), block
