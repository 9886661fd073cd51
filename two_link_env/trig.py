"""Sine and cosine for the compiled kernel: one branch-free ``sincos`` that vectorizes.

The model's only transcendental terms are ``sin``/``cos`` of the two joint angles (see
:func:`two_link_env.dynamics.trig_elements`), evaluated four times per RK4 step. The NumPy API
takes them from libm (:func:`sincos`); the step kernel compiles :func:`sincos_poly` in their
place, because a call into libm keeps the compiler from running the RK4 step of several arms in
one SIMD instruction stream, and libm computes sine and cosine with two range reductions.

:func:`sincos_poly` is plain arithmetic:

1. *Range reduction* (Cody and Waite): ``x = k·π/2 + r`` with ``k = floor(x·2/π + ½)`` and
   ``r = ((x - k·P1) - k·P2) - k·P3``, where ``P1 + P2 + P3`` is π/2 to 107 bits and ``P1``,
   ``P2`` have 27 significant bits, so that ``k·P1`` and ``k·P2`` are exact for ``|k| < 2**26``
   (``|x| < 1.05e8`` rad). ``|r| <= π/4`` (to rounding).
2. *Taylor polynomials* of ``sin r`` to degree 17 and ``cos r`` to degree 16, in Horner form in
   ``r²``. On ``|r| <= π/4`` the first omitted terms are below ``3e-18``, far under the
   rounding of the arithmetic itself.
3. *Quadrant* ``k mod 4`` selects and negates: ``sin x = (s, c, -s, -c)[k mod 4]``,
   ``cos x = (c, -s, -c, s)[k mod 4]``.

Accuracy (``tests/test_trig.py``, against NumPy's libm): absolute error at most ``2.3e-16``
(2 units in the last place for results in [0.5, 1)) for ``|x| <``
:data:`EXACT_REDUCTION_LIMIT` (1.05e8 rad). Beyond that the reduction loses ``k·P1``'s
exactness, and the error stays below the spacing of the doubles near ``x`` (an angle of 1e9 rad
is itself only known to 1.2e-7 rad); past about 1e16 rad the reduction fails altogether and the
values are only kept in [-1, 1]. Near the zeros of sin and cos the *relative* error can reach
tens of ulps (the absolute error stays as above). ``sin(-0.0) = -0.0``; NaN and ±inf give NaN,
so a diverging arm is still caught by the kernel's finiteness check.
Every operation is IEEE-rounded and nothing is contracted into FMAs, so a SIMD lane and a
scalar call give bit-identical results: the single and the vector env still agree exactly.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np

TWO_OVER_PI: Final = float.fromhex("0x1.45f306dc9c883p-1")
"""2/π rounded to double."""

PIO2_1: Final = float.fromhex("0x1.921fb54000000p+0")
"""π/2 rounded to 27 significant bits."""
PIO2_2: Final = float.fromhex("0x1.10b4610000000p-30")
"""``π/2 - PIO2_1`` rounded to 27 significant bits."""
PIO2_3: Final = float.fromhex("0x1.a62633145c06ep-58")
"""``π/2 - PIO2_1 - PIO2_2`` rounded to double."""

EXACT_REDUCTION_LIMIT: Final = 2.0**26 * PIO2_1
"""``|x|`` below which the reduction's products are exact (about 1.05e8 rad)."""

SIN_COEFFS: Final = tuple((-1) ** n / math.factorial(2 * n + 1) for n in range(1, 9))
"""``(-1)^n / (2n+1)!`` for ``n = 1..8``: ``sin r = r + r·z·P(z)``, ``z = r²``."""
COS_COEFFS: Final = tuple((-1) ** n / math.factorial(2 * n) for n in range(1, 9))
"""``(-1)^n / (2n)!`` for ``n = 1..8``: ``cos r = 1 + z·Q(z)``."""

_S1, _S2, _S3, _S4, _S5, _S6, _S7, _S8 = SIN_COEFFS
_C1, _C2, _C3, _C4, _C5, _C6, _C7, _C8 = COS_COEFFS


def sincos(x):
    """``(sin x, cos x)`` from libm (NumPy): the reference, used by the NumPy API."""
    return np.sin(x), np.cos(x)


def sincos_poly(x):
    """``(sin x, cos x)`` of a scalar by range reduction and polynomials (see the module doc).

    Branch-free (selects only), so that a compiled loop over arms vectorizes.
    """
    k = np.floor(x * TWO_OVER_PI + 0.5)
    r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3
    # Past |x| ~ 1e16 the reduction fails and r is no longer small; clamping it keeps both
    # results finite and in [-1, 1] (the spacing of such x exceeds 1 anyway). A reduced r has
    # |r| <= π/4 + tiny, so the clamp changes nothing else.
    r = np.minimum(np.maximum(r, -1.0), 1.0)
    z = r * r
    s = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * (_S6 + z * (_S7 + z * _S8)))))))  # fmt: skip  # noqa: E501
    c = 1.0 + z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * (_C6 + z * (_C7 + z * _C8)))))))  # fmt: skip  # noqa: E501
    s = np.copysign(s, r)  # sin(-0.0) = -0.0; no other value changes (|r·z·P| < |r|)
    quadrant = k - 4.0 * np.floor(k * 0.25)
    odd = (quadrant == 1.0) | (quadrant == 3.0)
    sin_abs = c if odd else s
    cos_abs = s if odd else c
    sin_x = -sin_abs if quadrant >= 2.0 else sin_abs
    cos_x = -cos_abs if (quadrant == 1.0) | (quadrant == 2.0) else cos_abs
    return sin_x, cos_x
