"""The report workflow end to end on a small design (tables, TOML; no plots)."""

from __future__ import annotations

import pytest

from multirotor_gym.identification.report import truth_study
from multirotor_gym.vehicles import VehicleSpec


@pytest.mark.slow
def test_small_truth_study(tmp_path):
    res = truth_study(
        tmp_path, block_size=80, n_blocks=2, coverage_repeats=3, plots=False, time_1e5=False, progress=lambda _m: None
    )
    text = (tmp_path / "report.md").read_text()
    for heading in ("Table 7", "Table 8", "Table 9", "Table 10", "Tables 3-6"):
        assert heading in text
    assert res["iv"]["i_optimal"] < res["iv"]["random"]
    assert res["max_rel_model1"] < 1e-6
    assert all(v["r2"] > 0.9 for v in res["identification"].validation[:5])
    VehicleSpec.from_toml(res["toml"])
