"""Softmax joint encoding: the LibPvrnn definition, an exact inverse, bad inputs."""

from __future__ import annotations

import numpy as np
import pytest

from torobo.pvrnn.config import PAPER_RANGES
from torobo.pvrnn.encoding import SoftmaxEncoding
from torobo.pvrnn.errors import DataError


def test_encoding_follows_definition():
    """p_i is proportional to exp(-(r_i - x)^2 / sigma), r = linspace(-0.1, 1.1, N_soft), x the
    angle normalised by its range."""
    enc = SoftmaxEncoding([[-1.0, 3.0]], n_soft=7, sigma=0.08)
    q = np.array([[0.6]])
    x = (0.6 + 1.0) / 4.0
    r = np.linspace(-0.1, 1.1, 7)
    p = np.exp(-((r - x) ** 2) / 0.08)
    np.testing.assert_allclose(enc.encode(q)[0, 0], p / p.sum(), rtol=1e-12)


@pytest.mark.parametrize(("n_soft", "sigma"), [(10, 0.05), (16, 0.02), (6, 0.1)])
def test_round_trip_below_1e3_rad_over_the_whole_range(n_soft, sigma):
    """decode(encode(q)) = q within 1e-3 rad (in fact ~1e-12) on a dense grid over every joint's
    range, including its ends, where the plain expectation is off by ~0.2 rad."""
    enc = SoftmaxEncoding(PAPER_RANGES, n_soft, sigma)
    q = np.stack([np.linspace(lo, hi, 20001) for lo, hi in PAPER_RANGES], axis=-1)
    err = np.abs(enc.decode(enc.encode(q)) - q)
    assert err.max() < 1e-9
    naive = enc.denormalize(enc.encode(q) @ enc.references)
    assert np.abs(naive - q).max() > 0.03  # why the exact inverse is needed


def test_decode_of_arbitrary_softmax_is_monotone_and_inside_range():
    """Any softmax decodes into the joint range; shifting mass upward never decreases the angle."""
    enc = SoftmaxEncoding(PAPER_RANGES)
    rng = np.random.default_rng(0)
    p = rng.dirichlet(np.ones(10), size=(500, 4))
    q = enc.decode(p)
    lo, hi = enc.ranges[:, 0], enc.ranges[:, 1]
    assert np.all(q >= lo)
    assert np.all(q <= hi)
    onehots = np.eye(10)[None].repeat(4, axis=0).transpose(1, 0, 2)  # (10, 4, 10)
    qs = enc.decode(0.9 * onehots + 0.01)
    assert np.all(np.diff(qs, axis=0) >= 0)


def test_bad_inputs():
    """NaN angles and wrong shapes are refused with a message."""
    enc = SoftmaxEncoding(PAPER_RANGES)
    with pytest.raises(DataError, match="NaN or inf"):
        enc.encode(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(DataError, match="last axis must be the 4 joints"):
        enc.encode(np.zeros(3))
    with pytest.raises(DataError, match=r"last axes must be \(4, 10\)"):
        enc.decode(np.full((4, 9), 0.1))


@pytest.mark.parametrize(("n_soft", "sigma"), [(10, 0.05), (21, 0.01), (6, 0.2)])
def test_inverse_of_the_expectation_matches_bisection(n_soft, sigma):
    """The table-plus-Newton inverse of E(x) equals a 200-step bisection to 1e-12 everywhere
    on [0, 1], including next to both ends."""
    enc = SoftmaxEncoding(np.array([[0.0, 1.0]]), n_soft, sigma)
    x_true = np.concatenate([np.linspace(0, 1, 1001), [1e-9, 1 - 1e-9, 1e-5, 1 - 1e-5]])
    m = enc.expectation(x_true[:, None])[:, 0]
    lo, hi = np.zeros_like(m), np.ones_like(m)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        below = enc.expectation(mid[:, None])[:, 0] < m
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    np.testing.assert_allclose(enc._invert_expectation(m), 0.5 * (lo + hi), atol=1e-12, rtol=0)
