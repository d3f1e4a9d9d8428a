"""Structural changes keep every env's numbers: today's rollouts against the recorded ones
(see `tests/rollouts.py` for what is recorded and when to re-record)."""

from tests.rollouts import compare, record


def test_rollouts_match_the_recorded_ones():
    problems = compare(record(), tolerance=1e-6)
    assert not problems, "\n".join(problems[:20])


def test_the_command_writes_only_when_asked(tmp_path, monkeypatch, capsys):
    """A mistyped or missing flag is a usage error and leaves the reference alone; --record
    writes the named file and --check compares against it, bit for bit."""
    import numpy as np
    import pytest

    from tests import rollouts

    before = rollouts.DATA.stat().st_mtime_ns
    for argv in ([], ["--help"], ["--chek"], ["--check", "--record"]):
        with pytest.raises(SystemExit):
            rollouts.main(argv)
    assert rollouts.DATA.stat().st_mtime_ns == before

    arrays = {"x": np.array([0.1, 0.2, 0.3])}
    monkeypatch.setattr(rollouts, "record", lambda: dict(arrays))
    path = tmp_path / "before.npz"
    assert rollouts.main(["--record", "--file", str(path)]) == 0
    assert rollouts.main(["--check", "--file", str(path)]) == 0
    arrays["x"] = arrays["x"] + 1e-15
    assert rollouts.main(["--check", "--file", str(path)]) == 1
    assert "not bit-identical" in capsys.readouterr().out
