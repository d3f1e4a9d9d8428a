"""Structural changes keep every env's numbers: today's rollouts against the recorded ones
(see `tests/rollouts.py` for what is recorded and when to re-record)."""

from tests.rollouts import compare, record


def test_rollouts_match_the_recorded_ones():
    problems = compare(record(), tolerance=1e-6)
    assert not problems, "\n".join(problems[:20])
