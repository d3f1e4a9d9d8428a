"""Morelli's orthogonal phase-optimised multisines (identification.multisine)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from multirotor_gym.identification.multisine import design_multisine, relative_peak_factor, schroeder_phases

PERIOD, BAND = 5.0, (0.2, 3.0)


@pytest.fixture(scope="module")
def ms():
    return design_multisine(4, PERIOD, BAND, [1.0, 2.0, 3.0, 4.0], names=["a", "e", "r", "t"])


def test_harmonics_are_distinct_interleaved_and_in_band(ms):
    sets = [set(k.astype(int)) for k in ms.harmonics]
    for i in range(4):
        for j in range(i + 1, 4):
            assert not sets[i] & sets[j], (i, j)
    union = sorted(set().union(*sets))
    # Every harmonic of 1/T inside the band is used once: k = 1..15 for 0.2-3 Hz at T = 5 s.
    assert union == list(range(1, 16))
    # Dealt in turn: input j holds the j-th, (j+4)-th, ... in-band harmonic, so each input spans the band.
    for j, k in enumerate(ms.harmonics):
        assert list(k.astype(int)) == union[j::4]
        f = ms.frequencies(j)
        assert BAND[0] - 1e-12 <= f.min() and f.max() <= BAND[1] + 1e-12


def test_inputs_are_mutually_orthogonal_over_the_period(ms):
    t = np.arange(4096) * (PERIOD / 4096)
    u = ms(t)
    gram = u.T @ u
    norms = np.sqrt(np.diag(gram))
    cos = gram / np.outer(norms, norms)
    off = cos[~np.eye(4, dtype=bool)]
    assert np.max(np.abs(off)) < 1e-12
    # ... and not by accident of the sampling: over half a period they are not orthogonal.
    half = ms(t[:2048])
    g2 = half.T @ half
    assert np.max(np.abs((g2 / np.sqrt(np.outer(np.diag(g2), np.diag(g2))))[~np.eye(4, dtype=bool)])) > 1e-3


def test_peak_factor_below_schroeder_start_and_zero_phase_sum(ms):
    t = np.arange(4096) * (PERIOD / 4096)
    start = design_multisine(4, PERIOD, BAND, 1.0, optimise=False)
    rpf, rpf_start = ms.relative_peak_factors(), start.relative_peak_factors()
    for j, k in enumerate(ms.harmonics):
        zero_phase = np.cos(2 * math.pi * np.outer(t, k) / PERIOD).sum(axis=1)
        assert rpf[j] <= rpf_start[j] + 1e-12
        assert rpf[j] < relative_peak_factor(zero_phase)
    assert np.all(rpf < 1.3)  # Morelli reports 1.01-1.1 for long inputs; these have 3-4 harmonics each
    assert np.mean(rpf) < np.mean(rpf_start)


def test_relative_peak_factor_definition():
    t = np.arange(1000) / 1000
    assert relative_peak_factor(3.0 * np.sin(2 * math.pi * 5 * t)) == pytest.approx(1.0, rel=1e-9)
    square = np.sign(np.sin(2 * math.pi * t + 0.1))
    assert relative_peak_factor(square) == pytest.approx(1 / math.sqrt(2), rel=1e-9)
    np.testing.assert_allclose(schroeder_phases(3), [0.0, -2 * math.pi / 3, -2 * math.pi])


def test_periodic_zero_start_and_peak_amplitude(ms):
    t = np.linspace(0.0, PERIOD, 777)
    np.testing.assert_allclose(ms(t + PERIOD), ms(t), atol=1e-12)
    np.testing.assert_allclose(ms(np.array([0.0]))[0], 0.0, atol=1e-9)
    _, u = ms.sample(20000)
    np.testing.assert_allclose(np.max(np.abs(u), axis=0), [1.0, 2.0, 3.0, 4.0], rtol=2e-3)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(n_inputs=0), "n_inputs"),
        (dict(period=-1.0), "period"),
        (dict(band=(2.0, 1.0)), "band"),
        (dict(band=(0.0, 1.0)), "band"),
        (dict(amplitudes=[1.0, -1.0]), "amplitudes"),
        (dict(band=(0.2, 0.3)), "fewer than n_inputs"),
        (dict(names=["a"]), "names"),
    ],
)
def test_bad_arguments_name_the_field(kwargs, match):
    args = dict(n_inputs=2, period=5.0, band=(0.2, 2.0), amplitudes=1.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        design_multisine(args.pop("n_inputs"), args.pop("period"), args.pop("band"), **args)
