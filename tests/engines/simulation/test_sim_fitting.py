"""fitting.py against closed-form Fourier coefficients, numpy and scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats
from xcski.engines.fitting import (
    FourierSeries,
    bland_altman,
    fit_fourier_auto,
    fourier_fit,
    nested_fit_residuals,
    pearson_r,
    r_squared,
    residual_histogram,
    rmse,
)

T = 0.59  # thesis stroke time, Table 2.3


def _uniform(n: int, period: float = T) -> np.ndarray:
    return np.arange(n) * (period / n)


def test_exact_trig_polynomial_recovered() -> None:
    t = np.linspace(0.0, 0.8, 333)
    w = 2 * np.pi / T
    y = 1.5 + 0.3 * np.cos(w * t) - 0.7 * np.sin(2 * w * t) + 0.05 * np.cos(3 * w * t)
    fit = fourier_fit(t, y, T, 4)
    assert fit.n_harmonics == 4
    np.testing.assert_allclose(fit.a0, 1.5, atol=1e-12)
    np.testing.assert_allclose(fit.a, [0.3, 0.0, 0.05, 0.0], atol=1e-12)
    np.testing.assert_allclose(fit.b, [0.0, -0.7, 0.0, 0.0], atol=1e-12)


def test_sawtooth_closed_form_coefficients() -> None:
    # y = t on [0, T): a0 = T/2, a_k = 0, b_k = -T/(πk)  (integrate t·sin(kωt) by parts)
    n = 40000
    t = _uniform(n) + 0.5 * T / n  # midpoints make the discrete sums converge at O(1/n²)
    fit = fourier_fit(t, t, T, 6)
    k = np.arange(1, 7)
    np.testing.assert_allclose(fit.a0, T / 2, rtol=1e-6)
    np.testing.assert_allclose(fit.a, 0.0, atol=1e-5)
    np.testing.assert_allclose(fit.b, -T / (np.pi * k), rtol=1e-4)


def test_square_wave_closed_form_coefficients() -> None:
    # sign(sin ωt): b_k = 4/(πk) for odd k, 0 otherwise
    n = 40000
    t = _uniform(n) + 0.5 * T / n
    y = np.sign(np.sin(2 * np.pi * t / T))
    fit = fourier_fit(t, y, T, 7)
    k = np.arange(1, 8)
    expected = np.where(k % 2 == 1, 4 / (np.pi * k), 0.0)
    np.testing.assert_allclose(fit.b, expected, atol=1e-4)
    np.testing.assert_allclose(fit.a, 0.0, atol=1e-4)


def test_analytic_derivatives_match_closed_form_and_finite_differences() -> None:
    w = 2 * np.pi / T
    fs = FourierSeries(period=T, a0=0.2, a=np.array([0.4, -0.1]), b=np.array([0.3, 0.25]))
    t = np.linspace(-0.3, 1.1, 57)
    y = 0.2 + 0.4 * np.cos(w * t) - 0.1 * np.cos(2 * w * t) + 0.3 * np.sin(w * t) + 0.25 * np.sin(2 * w * t)
    dy = (
        -0.4 * w * np.sin(w * t)
        + 0.2 * w * np.sin(2 * w * t)
        + 0.3 * w * np.cos(w * t)
        + 0.5 * w * np.cos(2 * w * t)
    )
    ddy = (
        -0.4 * w**2 * np.cos(w * t)
        + 0.4 * w**2 * np.cos(2 * w * t)
        - 0.3 * w**2 * np.sin(w * t)
        - 1.0 * w**2 * np.sin(2 * w * t)
    )
    np.testing.assert_allclose(fs(t), y, atol=1e-13)
    np.testing.assert_allclose(fs.derivative(t), dy, atol=1e-11)
    np.testing.assert_allclose(fs.derivative(t, order=2), ddy, atol=1e-9)
    h = 1e-5
    fd = (fs(t + h) - fs(t - h)) / (2 * h)
    np.testing.assert_allclose(fs.derivative(t), fd, rtol=1e-7, atol=1e-7)
    fd2 = (fs.derivative(t + h) - fs.derivative(t - h)) / (2 * h)
    np.testing.assert_allclose(fs.derivative(t, 2), fd2, rtol=1e-6, atol=1e-5)
    assert isinstance(fs(0.1), float)
    with pytest.raises(ValueError, match="order"):
        fs.derivative(t, order=3)


def test_auto_picks_fewest_harmonics_reaching_target() -> None:
    t = np.linspace(0.0, T, 200, endpoint=False)
    w = 2 * np.pi / T
    rng = np.random.default_rng(3)
    y = 800 + 300 * np.sin(w * t) + 120 * np.cos(3 * w * t) + rng.normal(0, 1.0, t.size)
    fit = fit_fourier_auto(t, y, T, max_harmonics=10, r2_target=0.999)
    # harmonic 3 carries 120 N of amplitude: two harmonics cannot reach R² = 0.999, three can
    assert fit.n_harmonics == 3
    assert r_squared(y, fit(t)) >= 0.999
    # unreachable target: the best (largest) count within the cap is returned
    noisy = rng.normal(size=21)
    best = fit_fourier_auto(np.linspace(0, 1, 21), noisy, 1.0, max_harmonics=50, r2_target=1.0)
    assert best.n_harmonics == 10


def test_nested_residuals_are_those_of_each_fit() -> None:
    # one QR for every harmonic count gives the residual of the separate least-squares fit of that count
    t = np.linspace(0.0, T, 590, endpoint=False)
    rng = np.random.default_rng(7)
    y = 300 * np.exp(-((t - 0.1) / 0.05) ** 2) + 40 * t + rng.normal(0, 2.0, t.size)
    ss = nested_fit_residuals(t, y, T, 10)
    assert ss.shape == (11,)
    for n in range(11):
        fit = fourier_fit(t, y, T, n)
        assert ss[n] == pytest.approx(float(np.sum((y - fit(t)) ** 2)), rel=1e-10)
    assert np.all(np.diff(ss) <= 1e-9 * ss[0])  # nested fits: more harmonics never fit worse
    with pytest.raises(ValueError, match="samples"):
        nested_fit_residuals(t[:5], y[:5], T, 3)


def test_pearson_against_scipy() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(size=500)
    b = 0.6 * a + rng.normal(size=500)
    assert pearson_r(a, b) == pytest.approx(stats.pearsonr(a, b).statistic, abs=1e-12)
    assert pearson_r(a, -a) == pytest.approx(-1.0)
    with pytest.raises(ValueError, match="constant"):
        pearson_r(a, np.ones_like(a))
    with pytest.raises(ValueError, match="same length"):
        pearson_r(a, b[:-1])


def test_r_squared_and_rmse_against_definitions() -> None:
    rng = np.random.default_rng(1)
    y = rng.normal(size=200)
    f = y + rng.normal(scale=0.1, size=200)
    # independent: scipy linregress r² equals R² of the least-squares line
    lr = stats.linregress(f, y)
    line = lr.intercept + lr.slope * f
    assert r_squared(y, line) == pytest.approx(lr.rvalue**2, abs=1e-12)
    assert rmse(y, f) == pytest.approx(np.linalg.norm(y - f) / np.sqrt(200), rel=1e-13)
    assert rmse(y, y) == 0.0


def test_bland_altman_definitions() -> None:
    a = np.array([10.0, 12.0, 9.0, 11.0, 13.0])
    b = np.array([9.0, 12.5, 8.0, 10.0, 12.0])
    ba = bland_altman(a, b)
    d = np.array([1.0, -0.5, 1.0, 1.0, 1.0])
    sd = np.sqrt(np.sum((d - 0.7) ** 2) / 4)  # ddof = 1
    assert ba.bias == pytest.approx(0.7)
    assert ba.sd == pytest.approx(sd)
    assert ba.sd == pytest.approx(stats.tstd(d))
    assert ba.lower == pytest.approx(0.7 - 1.96 * sd)
    assert ba.upper == pytest.approx(0.7 + 1.96 * sd)
    np.testing.assert_allclose(ba.mean, (a + b) / 2)
    np.testing.assert_allclose(ba.diff, d)
    assert ba.n == 5
    assert set(ba.as_dict()) == {"bias", "sd", "lower", "upper", "n"}


def test_residual_histogram() -> None:
    r = np.array([-1.0, -0.2, 0.0, 0.1, 0.9, 1.0])
    counts, edges = residual_histogram(r, bins=4)
    np.testing.assert_allclose(edges, [-1.0, -0.5, 0.0, 0.5, 1.0])
    np.testing.assert_allclose(counts, [1, 1, 2, 2])
    assert counts.sum() == r.size


def test_bad_input_errors() -> None:
    with pytest.raises(ValueError, match="period"):
        fourier_fit([0, 1, 2], [1, 2, 3], -1.0, 1)
    with pytest.raises(ValueError, match="samples"):
        fourier_fit([0, 1, 2], [1, 2, 3], 1.0, 2)
    with pytest.raises(ValueError, match="non-finite"):
        fourier_fit([0, 1, np.nan], [1, 2, 3], 1.0, 1)
    with pytest.raises(ValueError, match="same length"):
        FourierSeries(1.0, 0.0, np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match="bins"):
        residual_histogram([1.0, 2.0], bins=0)
