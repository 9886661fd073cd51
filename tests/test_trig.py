"""The kernel's polynomial sincos: constants, accuracy against libm, special values."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest

from two_link_env import kernel, trig

SINCOS = kernel._elements.sincos  # the compiled polynomial (what the step kernel inlines)


def _eval(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pairs = [SINCOS(float(v)) for v in x]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


def _significant_bits(v: float) -> int:
    m, _ = math.frexp(v)
    bits = 0
    while m != int(m):
        m *= 2
        bits += 1
    return bits


def test_reduction_constants() -> None:
    """P1 + P2 + P3 is π/2 to ~107 bits, and P1, P2 have 27 bits (so k·P1, k·P2 are exact)."""
    with mpmath.workprec(300):
        pio2 = mpmath.pi / 2
        assert _significant_bits(trig.PIO2_1) <= 27
        assert _significant_bits(trig.PIO2_2) <= 27
        total = mpmath.mpf(trig.PIO2_1) + mpmath.mpf(trig.PIO2_2) + mpmath.mpf(trig.PIO2_3)
        assert abs(total - pio2) < mpmath.mpf(2) ** -107
        assert float(2 / mpmath.pi) == trig.TWO_OVER_PI
    assert trig.SIN_COEFFS[0] == -1 / 6
    assert trig.COS_COEFFS[0] == -1 / 2
    assert trig.SIN_COEFFS[-1] == 1 / math.factorial(17)
    assert trig.COS_COEFFS[-1] == 1 / math.factorial(16)


@pytest.mark.parametrize("limit", [math.pi / 4, 10.0, 1e4, trig.EXACT_REDUCTION_LIMIT])
def test_absolute_error_at_most_2p3e_16(limit: float) -> None:
    x = np.random.default_rng(7).uniform(-limit, limit, 20_000)
    s, c = _eval(x)
    assert np.abs(s - np.sin(x)).max() <= 2.3e-16
    assert np.abs(c - np.cos(x)).max() <= 2.3e-16


def test_beyond_the_exact_reduction_error_stays_below_the_spacing_of_x() -> None:
    rng = np.random.default_rng(8)
    x = 10.0 ** rng.uniform(np.log10(trig.EXACT_REDUCTION_LIMIT), 15.0, 5_000)
    x *= rng.choice([-1.0, 1.0], x.size)
    s, c = _eval(x)
    assert np.all(np.abs(s - np.sin(x)) < np.spacing(np.abs(x)))
    assert np.all(np.abs(c - np.cos(x)) < np.spacing(np.abs(x)))


def test_absurd_arguments_stay_finite_and_bounded() -> None:
    """Past ~1e16 rad the reduction fails; the values stay in [-1, 1] up to the largest double."""
    x = 10.0 ** np.random.default_rng(9).uniform(15.0, 308.0, 5_000)
    s, c = _eval(np.concatenate([x, -x, [np.finfo(float).max, -np.finfo(float).max]]))
    assert np.all(np.abs(s) <= 1.0)
    assert np.all(np.abs(c) <= 1.0)


def test_multiples_of_half_pi_and_quadrants() -> None:
    k = np.arange(-4000, 4000)
    s, c = _eval(k * (math.pi / 2))
    np.testing.assert_allclose(s, np.sin(k * (math.pi / 2)), rtol=0, atol=1e-20)
    np.testing.assert_allclose(c, np.cos(k * (math.pi / 2)), rtol=0, atol=1e-20)
    assert SINCOS(0.0) == (0.0, 1.0)


@pytest.mark.parametrize("v", [math.nan, math.inf, -math.inf])
def test_non_finite_gives_nan(v: float) -> None:
    s, c = SINCOS(v)
    assert math.isnan(s)
    assert math.isnan(c)


def test_signed_zero() -> None:
    s, c = SINCOS(-0.0)
    assert math.copysign(1.0, s) == -1.0
    assert s == 0.0
    assert c == 1.0


def _bits(values: tuple[float, float]) -> list[int]:
    return np.array(values, dtype=np.float64).view(np.int64).tolist()


def test_interpreted_equals_compiled() -> None:
    """Plain Python (NUMBA_DISABLE_JIT) and the compiled code round identically, bit for bit."""
    x = np.random.default_rng(3).uniform(-50, 50, 500)
    special = [-0.0, 0.0, math.nan, 1e10, -3e17, 1e300, math.pi / 4, -math.pi / 2]
    with np.errstate(invalid="ignore", over="ignore"):
        for v in [*x.tolist(), *special]:
            assert _bits(trig.sincos_poly(v)) == _bits(SINCOS(v)), v
