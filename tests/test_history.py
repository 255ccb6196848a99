"""Determinism across a process's history (issue 26): a run's bytes must not depend on what ran before it in the
same process, as in ``compare`` (one process, one scenario after the other) and in a sweep's worker."""

from __future__ import annotations

from test_cli import _run as quadturn

SHORT = ("--set", "duration=4", "--no-report", "--quiet")


def test_a_run_after_other_scenarios_in_the_same_process_gives_the_bytes_of_the_run_alone(tmp_path):
    """With the default contact solver (Dantzig), paper_variable_impedance run alone and the same run after
    straight_trot and flat_turn in one ``compare`` process give byte-identical tables. (With the opt-in NSGS they do
    not, after two 60 s runs: README, "Friction and the contact solver"; not reproduced in a few seconds.)"""
    alone = quadturn("run", "paper_variable_impedance", *SHORT, "--out", str(tmp_path / "alone"))
    after = quadturn("compare", "straight_trot", "flat_turn", "paper_variable_impedance", *SHORT,
                     "--out", str(tmp_path / "after"))
    assert alone.returncode == 0 and after.returncode == 0, alone.stderr + after.stderr
    first = (tmp_path / "alone" / "timeseries.csv").read_bytes()
    assert len(first) > 10_000
    assert (tmp_path / "after" / "paper_variable_impedance" / "timeseries.csv").read_bytes() == first
