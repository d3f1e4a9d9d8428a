"""Experiment design: I-optimal coordinate exchange against random and Latin-hypercube designs."""

from __future__ import annotations

import numpy as np
import pytest

from multirotor_gym.identification.design import (
    Factor,
    compare_designs,
    decode,
    i_optimal_blocks,
    integrated_variance,
    quadratic_terms,
    table1_terms,
    table2_factors,
)


def test_table2_in_si():
    f = {x.name: x for x in table2_factors()}
    assert f["u"].high == pytest.approx(18.288) and f["w"].low == pytest.approx(-18.288)
    assert f["w"].high == pytest.approx(8.7 * 0.3048)
    assert f["p"].high == pytest.approx(2 * np.pi)
    assert (f["Omega4"].low, f["Omega4"].high) == (193.0, 711.0)
    np.testing.assert_allclose(decode([-1.0, 0.0, 1.0], [Factor("a", "", 2.0, 4.0)] * 3), [2.0, 3.0, 4.0])


def test_integrated_variance_hand_worked():
    """One factor on [-1, 1], model (1, x): W = diag(1, 1/3); a design at -1, +1 (n each)
    has F'F = diag(2n, 2n), so IV = (1 + 1/3) / (2n)."""
    fac = [Factor("x", "", -1.0, 1.0)]

    def model(x):
        return np.column_stack([np.ones(len(x)), x[:, 0]])

    design = np.array([[-1.0], [1.0]] * 5)
    assert integrated_variance(design, model, fac) == pytest.approx((4 / 3) / 10, rel=1e-3)


def test_i_optimal_beats_random_and_latin_hypercube():
    fac = [Factor(n, "", -1.0, 1.0) for n in "abc"]
    design = i_optimal_blocks(quadratic_terms, fac, block_size=20, n_blocks=2, seed=1, progress=lambda _m: None)
    cmp = compare_designs(design, quadratic_terms, seed=1)
    assert cmp["i_optimal"] < 0.8 * cmp["random"]
    assert cmp["i_optimal"] < 0.8 * cmp["latin_hypercube"]
    # Augmentation: the second block lowers IV further, the first block's points stay put.
    assert design.iv[1] < design.iv[0]
    assert np.all(np.abs(design.coded[0]) <= 1) and design.coded[1].shape == (20, 3)


def test_table1_terms_shape():
    x = decode(np.zeros((5, 10)), table2_factors())
    assert table1_terms("model3")(x).shape == (5, 9 + 7 * 4)
    assert table1_terms("model1")(x).shape == (5, 9 + 8 * 4 + 2)
