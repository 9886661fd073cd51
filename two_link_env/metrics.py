"""Control-performance metrics of a joint over an episode (or a batch), as pure NumPy functions.

Every function takes plain arrays sampled on a time grid ``t`` (s): the tracking error
``e = q - qd`` (rad) at each sample and, for the torque metrics, the applied torque ``tau`` (N·m)
held constant from each sample to the next (zero-order hold, as the env applies it). The last
torque sample is held for one more period of the grid (the median step of ``t``).

Conventions, chosen so that numbers are comparable across policies and scenarios:

* Error integrals (IAE, ISE, ITAE) use the trapezoidal rule on the samples; ``t`` is measured
  from ``t[0]`` (so ITAE weights the error by the time since the start of the episode).
* Settling time is the first sample time after which ``|e|`` stays strictly inside a band, either
  relative to the initial error (``rel_band * |e[0]|``, 2 % by default, as
  :func:`control.step_info` does for a step from rest) or absolute (rad). A joint that is still
  outside the band at the last sample has **not settled**: the time is ``inf`` and the matching
  ``settled_*`` flag is ``False``. With no initial error the relative band is undefined
  (``nan``). Every function always returns a Python ``float`` or ``bool``, whatever the data,
  so tables never change type.
* Overshoot is the largest excursion past the target, in percent of the initial error
  (``control.step_info``'s ``Overshoot`` for a step response).
* Chattering is measured three ways: the total variation of the torque per second (N·m/s),
  the share of the torque's power (mean removed) above a cut-off frequency, and the
  frequency-weighted smoothness ``Sm`` of the torque's amplitude spectrum (N·m) that Mysore
  et al. introduced with CAPS (:func:`spectral_smoothness`). Lower is smoother for all three.

This module imports only NumPy.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from two_link_env.constraints import CONSTRAINT_METRIC_NAMES, CONSTRAINT_METRIC_UNITS

DEFAULT_REL_BAND: Final = 0.02
"""Settling band relative to the initial error (2 %)."""
DEFAULT_ABS_BAND: Final = 0.01
"""Absolute settling band (rad), about 0.57°."""
DEFAULT_TAIL: Final = 0.1
"""Fraction of the episode (at its end) used for steady-state error and success."""
DEFAULT_SUCCESS_TOL: Final = 0.02
"""Success tolerance on ``|e|`` over the tail of the episode (rad), about 1.1°."""
DEFAULT_CUTOFF_HZ: Final = 10.0
"""Cut-off frequency (Hz) above which torque power counts as chattering."""
SATURATION_RTOL: Final = 1e-6
"""A torque counts as saturated when ``|tau| >= (1 - SATURATION_RTOL) * max_torque``."""

SIGNAL_METRIC_NAMES: Final = (
    "settling_time_rel",
    "settled_rel",
    "settling_time_abs",
    "settled_abs",
    "iae",
    "ise",
    "itae",
    "rms",
    "overshoot",
    "steady_state_error",
    "tail_error",
    "peak_torque",
    "control_energy",
    "torque_variation",
    "hf_power_share",
    "spectral_smoothness",
    "saturation_fraction",
    "success",
)
"""Keys of :func:`joint_metrics`: the metrics of an error and a torque signal, in table order."""

METRIC_NAMES: Final = (*SIGNAL_METRIC_NAMES, *CONSTRAINT_METRIC_NAMES)
"""Every per-joint metric of an episode, in table order: the signal metrics, then the joint
limits' constraint metrics (:mod:`two_link_env.constraints`; 0 without limits)."""

METRIC_UNITS: Final = {
    "settling_time_rel": "s",
    "settled_rel": "-",
    "settling_time_abs": "s",
    "settled_abs": "-",
    "iae": "rad·s",
    "ise": "rad²·s",
    "itae": "rad·s²",
    "rms": "rad",
    "overshoot": "%",
    "steady_state_error": "rad",
    "tail_error": "rad",
    "peak_torque": "N·m",
    "control_energy": "N²·m²·s",
    "torque_variation": "N·m/s",
    "hf_power_share": "-",
    "spectral_smoothness": "N·m",
    "saturation_fraction": "-",
    "success": "-",
    **CONSTRAINT_METRIC_UNITS,
}
"""Unit of each metric."""


def _signal(name: str, value: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} must have at least one sample")
    return arr


def _time_and(t: ArrayLike, name: str, y: ArrayLike) -> tuple[NDArray, NDArray]:
    t = _signal("t", t)
    y = _signal(name, y)
    if t.shape != y.shape:
        raise ValueError(f"t and {name} must have the same length, got {t.size} and {y.size}")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise ValueError("t must be strictly increasing")
    return t, y


def _step(t: NDArray[np.float64]) -> float:
    """Sample period of the grid (median step); 0 for a single sample."""
    return float(np.median(np.diff(t))) if t.size > 1 else 0.0


def _trapezoid_weights(t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Weights ``w`` with ``Σ w_k y_k`` the trapezoidal integral of samples ``y`` over ``t``."""
    if t.size < 2:
        return np.zeros(t.size)
    dt = np.diff(t)
    return 0.5 * (np.append(dt, 0.0) + np.append(0.0, dt))


def _trapezoid_rows(y: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Trapezoidal integral of every row of ``y`` (shape ``(n_rows, len(t))``) over ``t``."""
    return np.sum(y * _trapezoid_weights(t), axis=1)


def _hold_weights(t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Duration each zero-order-hold sample is applied (the last one: one more grid step)."""
    return np.append(np.diff(t), _step(t))


def settling_time(t: ArrayLike, e: ArrayLike, band: float) -> float:
    """First time after which ``|e| < band`` holds at every later sample.

    Args:
        t: Sample times (s), strictly increasing.
        e: Error at each sample.
        band: Half-width of the band (same unit as ``e``), > 0.

    Returns:
        The settling time measured from ``t[0]`` (s); ``0.0`` if ``e`` never leaves the band,
        ``inf`` if it is outside the band at the last sample (not settled).

    Raises:
        ValueError: For mismatched or empty arrays, or ``band <= 0``.
    """
    t, e = _time_and(t, "e", e)
    if not (band > 0 and math.isfinite(band)):
        raise ValueError(f"band must be a finite number > 0, got {band}")
    return float(_batch_settling(t, e[None], np.array([float(band)]))[0])


def iae(t: ArrayLike, e: ArrayLike) -> float:
    """Integral of the absolute error ``∫|e| dt`` (trapezoidal)."""
    t, e = _time_and(t, "e", e)
    return float(_trapezoid_rows(np.abs(e)[None], t)[0])


def ise(t: ArrayLike, e: ArrayLike) -> float:
    """Integral of the squared error ``∫e² dt`` (trapezoidal)."""
    t, e = _time_and(t, "e", e)
    return float(_trapezoid_rows((e * e)[None], t)[0])


def itae(t: ArrayLike, e: ArrayLike) -> float:
    """Integral of time-weighted absolute error ``∫(t - t0)|e| dt`` (trapezoidal)."""
    t, e = _time_and(t, "e", e)
    return float(_trapezoid_rows(((t - t[0]) * np.abs(e))[None], t)[0])


def rms(e: ArrayLike) -> float:
    """Root mean square of the error samples."""
    e = _signal("e", e)
    return float(np.sqrt(np.mean(e * e)))


def overshoot(e: ArrayLike) -> float:
    """Largest excursion past the target, in percent of the initial error ``|e[0]|``.

    The target is crossed when ``e`` changes sign relative to ``e[0]``; the overshoot is
    ``100 * max(0, max(-sign(e0) * e)) / |e0|``. It is ``0.0`` when ``e[0] == 0`` (no step).
    """
    return float(_overshoot_rows(_signal("e", e)[None])[0])


def _overshoot_rows(e: NDArray[np.float64]) -> NDArray[np.float64]:
    e0 = e[:, 0]
    step = (e0 != 0.0) & np.isfinite(e0)
    with np.errstate(invalid="ignore", divide="ignore"):
        past = np.nanmax(-np.copysign(1.0, e0)[:, None] * e, axis=1)
        return np.where(step, 100.0 * np.maximum(0.0, past) / np.abs(e0), 0.0)


def _tail(t: NDArray[np.float64], tail: float) -> NDArray[np.bool_]:
    if not 0.0 < tail <= 1.0:
        raise ValueError(f"tail must be in (0, 1], got {tail}")
    duration = float(t[-1] - t[0])
    mask = t >= t[-1] - tail * duration
    mask[-1] = True
    return mask


def steady_state_error(t: ArrayLike, e: ArrayLike, tail: float = DEFAULT_TAIL) -> float:
    """Mean ``|e|`` over the last ``tail`` fraction of the episode (rad)."""
    t, e = _time_and(t, "e", e)
    return float(np.mean(np.abs(e[_tail(t, tail)])))


def tail_error(t: ArrayLike, e: ArrayLike, tail: float = DEFAULT_TAIL) -> float:
    """Largest ``|e|`` over the last ``tail`` fraction of the episode (rad).

    :func:`success` is ``tail_error <= tol``: the episode reached the target and stayed there.
    """
    t, e = _time_and(t, "e", e)
    return float(np.max(np.abs(e[_tail(t, tail)])))


def success(
    t: ArrayLike, e: ArrayLike, tol: float = DEFAULT_SUCCESS_TOL, tail: float = DEFAULT_TAIL
) -> bool:
    """Whether ``|e| <= tol`` at every sample of the last ``tail`` fraction (reached and stayed)."""
    t, e = _time_and(t, "e", e)
    if not tol > 0:
        raise ValueError(f"tol must be > 0, got {tol}")
    return bool(np.all(np.abs(e[_tail(t, tail)]) <= tol))


def peak_torque(tau: ArrayLike) -> float:
    """Largest ``|tau|`` (N·m)."""
    tau = _signal("tau", tau)
    return float(np.max(np.abs(tau)))


def control_energy(t: ArrayLike, tau: ArrayLike) -> float:
    """``∫tau² dt`` with the torque held over each sample period (N²·m²·s)."""
    t, tau = _time_and(t, "tau", tau)
    return float(np.sum(tau * tau * _hold_weights(t)))


def torque_variation(t: ArrayLike, tau: ArrayLike) -> float:
    """Total variation of the torque per second, ``Σ|Δtau| / duration`` (N·m/s)."""
    t, tau = _time_and(t, "tau", tau)
    return float(_variation_rows(t, tau[None])[0])


def _variation_rows(t: NDArray[np.float64], tau: NDArray[np.float64]) -> NDArray[np.float64]:
    duration = float(np.sum(_hold_weights(t)))
    if tau.shape[1] < 2 or duration <= 0:
        return np.zeros(tau.shape[0])
    return np.sum(np.abs(np.diff(tau, axis=1)), axis=1) / duration


def hf_power_share(t: ArrayLike, tau: ArrayLike, cutoff: float = DEFAULT_CUTOFF_HZ) -> float:
    """Share of the torque's power (mean removed) at frequencies above ``cutoff`` (Hz).

    Computed from the one-sided periodogram of the uniformly sampled torque; ``0.0`` for a
    constant torque. A cut-off at or above the Nyquist frequency gives ``0.0``.
    """
    t, tau = _time_and(t, "tau", tau)
    if not cutoff > 0:
        raise ValueError(f"cutoff must be > 0 Hz, got {cutoff}")
    return float(_hf_rows(t, tau[None], cutoff)[0])


def _hf_rows(t: NDArray[np.float64], tau: NDArray[np.float64], cutoff: float) -> NDArray:
    n_rows, n = tau.shape
    if n < 2:
        return np.zeros(n_rows)
    x = tau - np.mean(tau, axis=1, keepdims=True)
    power = np.abs(np.fft.rfft(x, axis=1)) ** 2
    freqs = np.fft.rfftfreq(n, d=_step(t))
    total = np.sum(power, axis=1)
    # (boolean column indexing returns Fortran order, whose sums round differently: copy to C)
    high = np.sum(np.ascontiguousarray(power[:, freqs > cutoff]), axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0.0, high / total, 0.0)


def spectral_smoothness(tau: ArrayLike) -> float:
    r"""Frequency-weighted smoothness ``Sm`` of the torque's amplitude spectrum (N·m).

    The smoothness measure of CAPS (Mysore, Mabsout, Mancuso and Saenko, "Regularizing Action
    Policies for Smooth Control with Reinforcement Learning", ICRA 2021)::

        Sm = 2 / (n f_s) · Σ_i M_i f_i

    over the one-sided spectrum of ``n`` uniformly spaced torque samples taken at rate ``f_s``:
    ``M_i = |X_i|`` is the magnitude of their discrete Fourier transform ``X`` at frequency
    ``f_i = i f_s / n``, ``i = 1 ... ⌊n/2⌋``, so that ``2 M_i / n`` is the amplitude ``A_i`` of
    that component (the Nyquist bin of an even ``n`` has no mirror image and counts once:
    ``A_i = M_i / n``). So ``Sm = Σ_i A_i · f_i / f_s = Σ_i A_i · i / n``: every component's
    amplitude weighted by its frequency in units of the sampling rate (0 to ½), and ``f_s``
    itself cancels. Hence:

    * a sinusoid of amplitude ``A`` at a frequency ``f`` that fits a whole number of periods
      in the samples scores ``A f / f_s``: at 1 Hz sampled every 0.01 s, ``A / 100``;
    * a torque alternating ``±A`` every sample (the Nyquist frequency) scores ``A / 2``;
    * a constant scores 0 (the mean, at ``f = 0``, has no weight), and ``Sm`` of ``c τ + b``
      is ``|c|`` times that of ``τ``.

    Compare runs of equal period and duration, as Mysore et al. compare policies on one task:
    the same continuous torque scores less when sampled faster (its components sit at lower
    fractions of ``f_s``), and a broadband signal scores more over more samples (its amplitude
    spreads over more bins). Lower is smoother.

    Args:
        tau: Torque samples (N·m), uniformly spaced in time.

    Returns:
        ``Sm`` (N·m); 0 for a single sample.
    """
    return float(_smoothness_rows(_signal("tau", tau)[None])[0])


def _smoothness_rows(tau: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`spectral_smoothness` of every row of ``tau``, ``Σ_i A_i i / n``."""
    n_rows, n = tau.shape
    if n < 2:
        return np.zeros(n_rows)
    x = tau - np.mean(tau, axis=1, keepdims=True)
    amplitude = np.abs(np.fft.rfft(x, axis=1)) * (2.0 / n)
    if n % 2 == 0:
        amplitude[:, -1] *= 0.5  # the Nyquist bin has no mirror image
    # f_i / f_s = i / n
    return np.sum(amplitude * (np.arange(amplitude.shape[1]) / n), axis=1)


def saturation_fraction(tau: ArrayLike, max_torque: float) -> float:
    """Fraction of samples where ``|tau|`` is at the limit ``max_torque`` (N·m)."""
    tau = _signal("tau", tau)
    if not max_torque > 0:
        raise ValueError(f"max_torque must be > 0, got {max_torque}")
    return float(np.mean(np.abs(tau) >= (1.0 - SATURATION_RTOL) * max_torque))


def _check_options(
    rel_band: float, abs_band: float, tail: float, success_tol: float, cutoff: float
) -> None:
    for name, value in (("rel_band", rel_band), ("abs_band", abs_band)):
        if not (value > 0 and math.isfinite(value)):
            raise ValueError(f"{name} must be a finite number > 0, got {value}")
    if not 0.0 < tail <= 1.0:
        raise ValueError(f"tail must be in (0, 1], got {tail}")
    if not success_tol > 0:
        raise ValueError(f"success_tol must be > 0, got {success_tol}")
    if not cutoff > 0:
        raise ValueError(f"cutoff must be > 0 Hz, got {cutoff}")


def _batch_signals(t: ArrayLike, e: ArrayLike, tau: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    t = _signal("t", t)
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise ValueError("t must be strictly increasing")
    e = np.ascontiguousarray(e, dtype=np.float64)
    tau = np.ascontiguousarray(tau, dtype=np.float64)
    if e.ndim != 2 or e.shape[1] != t.size or tau.shape != e.shape:
        raise ValueError(
            f"e and tau must both have shape (n_episodes, len(t)={t.size}), got {e.shape} and "
            f"{tau.shape}"
        )
    if e.shape[0] == 0:
        raise ValueError("e must hold at least one episode")
    return t, e, tau


def _batch_settling(t: NDArray, e: NDArray, band: NDArray) -> NDArray[np.float64]:
    """:func:`settling_time` of every row of ``e`` with a per-row ``band`` (``nan`` band: nan)."""
    outside = ~(np.abs(e) < band[:, None])  # NaN counts as outside
    n = t.size
    last_outside = n - 1 - np.argmax(outside[:, ::-1], axis=1)
    first_inside = np.where(outside.any(axis=1), last_outside + 1, 0)
    out = np.where(first_inside >= n, math.inf, t[np.minimum(first_inside, n - 1)] - t[0])
    return np.where(np.isnan(band), math.nan, out)


def batch_joint_metrics(
    t: ArrayLike,
    e: ArrayLike,
    tau: ArrayLike,
    *,
    max_torque: float = math.inf,
    rel_band: float = DEFAULT_REL_BAND,
    abs_band: float = DEFAULT_ABS_BAND,
    tail: float = DEFAULT_TAIL,
    success_tol: float = DEFAULT_SUCCESS_TOL,
    cutoff: float = DEFAULT_CUTOFF_HZ,
) -> dict[str, NDArray]:
    """All metrics of one joint for a batch of episodes on the same time grid.

    The formulas are those of the single-signal functions above, applied along the last axis, so
    row ``i`` gives exactly :func:`joint_metrics` of ``(t, e[i], tau[i])`` (that function is this
    one with one row).

    Args:
        t: Sample times (s), shape ``(n,)``, strictly increasing.
        e: Tracking errors ``q - qd`` (rad), shape ``(n_episodes, n)``.
        tau: Applied torques (N·m), shape ``(n_episodes, n)``, each held until the next sample.
        max_torque: The joint's torque limit (N·m); ``inf`` gives a saturation fraction of 0.
        rel_band: Settling band as a fraction of ``|e[:, 0]|``, > 0.
        abs_band: Absolute settling band (rad), > 0.
        tail: Fraction of the episode at its end used for steady state and success, in (0, 1].
        success_tol: Success tolerance on ``|e|`` over the tail (rad), > 0.
        cutoff: Chattering cut-off frequency (Hz), > 0.

    Returns:
        ``{name: array (n_episodes,)}`` for every name of :data:`SIGNAL_METRIC_NAMES` (float64,
        or bool for ``settled_*`` and ``success``).

    Raises:
        ValueError: For mismatched shapes, a non-increasing ``t`` or an option out of range.
    """
    t, e, tau = _batch_signals(t, e, tau)
    _check_options(rel_band, abs_band, tail, success_tol, cutoff)
    n_ep = e.shape[0]
    abs_e = np.abs(e)
    e0 = abs_e[:, 0]
    # no initial error (a tracking task started on its reference): no relative band
    rel = np.where((e0 > 0) & np.isfinite(e0), rel_band * e0, math.nan)
    ts_rel = _batch_settling(t, e, rel)
    ts_abs = _batch_settling(t, e, np.full(n_ep, float(abs_band)))
    iae_ = _trapezoid_rows(abs_e, t)
    ise_ = _trapezoid_rows(e * e, t)
    itae_ = _trapezoid_rows((t - t[0]) * abs_e, t)
    mask = _tail(t, tail)
    tail_abs = np.ascontiguousarray(abs_e[:, mask])  # C order: row sums as for one row
    weights = _hold_weights(t)
    if math.isinf(max_torque):
        saturation = np.zeros(n_ep)
    else:
        if not max_torque > 0:
            raise ValueError(f"max_torque must be > 0, got {max_torque}")
        saturation = np.mean(np.abs(tau) >= (1.0 - SATURATION_RTOL) * max_torque, axis=1)
    return {
        "settling_time_rel": ts_rel,
        "settled_rel": np.isfinite(ts_rel),
        "settling_time_abs": ts_abs,
        "settled_abs": np.isfinite(ts_abs),
        "iae": iae_,
        "ise": ise_,
        "itae": itae_,
        "rms": np.sqrt(np.mean(e * e, axis=1)),
        "overshoot": _overshoot_rows(e),
        "steady_state_error": np.mean(tail_abs, axis=1),
        "tail_error": np.max(tail_abs, axis=1),
        "peak_torque": np.max(np.abs(tau), axis=1),
        "control_energy": np.sum(tau * tau * weights, axis=1),
        "torque_variation": _variation_rows(t, tau),
        "hf_power_share": _hf_rows(t, tau, cutoff),
        "spectral_smoothness": _smoothness_rows(tau),
        "saturation_fraction": saturation,
        "success": np.all(tail_abs <= success_tol, axis=1),
    }


def joint_metrics(
    t: ArrayLike,
    e: ArrayLike,
    tau: ArrayLike,
    *,
    max_torque: float = math.inf,
    rel_band: float = DEFAULT_REL_BAND,
    abs_band: float = DEFAULT_ABS_BAND,
    tail: float = DEFAULT_TAIL,
    success_tol: float = DEFAULT_SUCCESS_TOL,
    cutoff: float = DEFAULT_CUTOFF_HZ,
) -> dict[str, float | bool]:
    """All signal metrics of one joint over one episode, keyed by :data:`SIGNAL_METRIC_NAMES`.

    Args:
        t: Sample times (s), strictly increasing.
        e: Tracking error ``q - qd`` at each sample (rad).
        tau: Applied torque at each sample (N·m), held until the next sample.
        max_torque: The joint's torque limit (N·m); ``inf`` gives a saturation fraction of 0.
        rel_band: Settling band as a fraction of ``|e[0]|``, > 0.
        abs_band: Absolute settling band (rad), > 0.
        tail: Fraction of the episode at its end used for steady state and success, in (0, 1].
        success_tol: Success tolerance on ``|e|`` (rad), > 0.
        cutoff: Chattering cut-off frequency (Hz), > 0.

    Returns:
        A dict with a Python ``float`` or ``bool`` under every name of
        :data:`SIGNAL_METRIC_NAMES`.
        When ``e[0] == 0`` (a tracking task started on its reference) the relative band is
        undefined: ``settling_time_rel`` is then ``nan`` and ``settled_rel`` is ``False``; use
        the absolute band.
    """
    t, e = _time_and(t, "e", e)
    _, tau = _time_and(t, "tau", tau)
    batch = batch_joint_metrics(
        t, e[None], tau[None], max_torque=max_torque, rel_band=rel_band, abs_band=abs_band,
        tail=tail, success_tol=success_tol, cutoff=cutoff,
    )  # fmt: skip
    return {name: batch[name][0].item() for name in SIGNAL_METRIC_NAMES}


def episode_metrics(
    t: ArrayLike,
    e: ArrayLike,
    tau: ArrayLike,
    *,
    max_torque: ArrayLike = (math.inf, math.inf),
    **kwargs: float,
) -> list[dict[str, float | bool]]:
    """:func:`joint_metrics` for every joint of one episode.

    Args:
        t: Sample times (s), shape ``(n_samples,)``.
        e: Errors (rad), shape ``(n_samples, n_joints)``.
        tau: Torques (N·m), shape ``(n_samples, n_joints)``.
        max_torque: Per-joint torque limits (N·m), shape ``(n_joints,)``.
        **kwargs: Passed to :func:`joint_metrics` (bands, tail, tolerance, cut-off).

    Returns:
        One dict per joint, joint 1 first.
    """
    e = np.asarray(e, dtype=np.float64)
    tau = np.asarray(tau, dtype=np.float64)
    if e.ndim != 2 or tau.shape != e.shape:
        raise ValueError(
            f"e and tau must both have shape (n_samples, n_joints), got {e.shape} and {tau.shape}"
        )
    limits = np.broadcast_to(np.asarray(max_torque, dtype=np.float64), (e.shape[1],))
    return [
        joint_metrics(t, e[:, j], tau[:, j], max_torque=float(limits[j]), **kwargs)
        for j in range(e.shape[1])
    ]
