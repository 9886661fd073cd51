import math

import control
import numpy as np
import pytest

from two_link_env import metrics as M


def second_order_step(zeta=0.3, wn=2.0, t_end=15.0, n=15001):
    sys = control.tf([wn**2], [1.0, 2 * zeta * wn, wn**2])
    t = np.linspace(0.0, t_end, n)
    resp = control.step_response(sys, t)
    return sys, np.asarray(resp.time), np.asarray(resp.outputs).reshape(-1)


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.9])
def test_settling_and_overshoot_match_control_step_info(zeta):
    _sys, t, y = second_order_step(zeta=zeta)
    info = control.step_info(y, t, yfinal=1.0, SettlingTimeThreshold=0.02)
    e = y - 1.0  # error relative to the target, initial error -1
    m = M.joint_metrics(t, e, np.zeros_like(t))
    assert m["settling_time_rel"] == pytest.approx(info["SettlingTime"], abs=1e-12)
    assert m["overshoot"] == pytest.approx(info["Overshoot"], rel=1e-9, abs=1e-12)
    assert m["settled_rel"] is True


def test_first_order_decay_closed_forms():
    e0, tau, t_end = 0.8, 0.5, 5.0
    t = np.linspace(0.0, t_end, 200001)
    e = e0 * np.exp(-t / tau)
    x = math.exp(-t_end / tau)
    assert M.iae(t, e) == pytest.approx(e0 * tau * (1 - x), rel=1e-8)
    assert M.ise(t, e) == pytest.approx(0.5 * e0**2 * tau * (1 - x**2), rel=1e-8)
    assert M.itae(t, e) == pytest.approx(e0 * tau**2 * (1 - (1 + t_end / tau) * x), rel=1e-8)
    dt = t[1] - t[0]
    assert M.settling_time(t, e, 0.02 * e0) == pytest.approx(tau * math.log(50.0), abs=dt)
    assert M.settling_time(t, e, 0.01) == pytest.approx(tau * math.log(e0 / 0.01), abs=dt)
    assert M.overshoot(e) == 0.0
    rms_exact = math.sqrt(0.5 * e0**2 * tau * (1 - x**2) / t_end)
    assert M.rms(e) == pytest.approx(rms_exact, rel=1e-4)
    # the tail (last 10 %) of an exponential: mean of e over [0.9 T, T]
    a = 0.9 * t_end
    tail_mean = e0 * tau * (math.exp(-a / tau) - x) / (t_end - a)
    assert M.steady_state_error(t, e, tail=0.1) == pytest.approx(tail_mean, rel=1e-3)
    assert M.success(t, e, tol=0.01) is True
    assert M.success(t, e, tol=1e-6) is False


def test_not_settled_is_explicit_and_types_are_stable():
    t = np.linspace(0, 10, 1001)
    for e in (np.sin(t) + 0.5, np.exp(-t), np.zeros_like(t), np.full_like(t, 0.3)):
        m = M.joint_metrics(t, e, np.cos(t) * 10, max_torque=20.0)
        assert list(m) == list(M.SIGNAL_METRIC_NAMES)
        for key, value in m.items():
            expected = bool if key in ("settled_rel", "settled_abs", "success") else float
            assert type(value) is expected, key
    m = M.joint_metrics(t, np.sin(t) + 0.5, np.zeros_like(t))
    assert m["settling_time_rel"] == math.inf
    assert m["settled_rel"] is False
    assert m["settling_time_abs"] == math.inf
    assert m["settled_abs"] is False
    const = M.joint_metrics(t, np.full_like(t, 0.3), np.zeros_like(t))
    assert const["settling_time_rel"] == math.inf  # never inside 2 % of its own initial error...
    zero = M.joint_metrics(t, np.zeros_like(t), np.zeros_like(t))
    assert math.isnan(zero["settling_time_rel"])  # no initial error: no relative band
    assert zero["settled_rel"] is False
    assert zero["settling_time_abs"] == 0.0
    assert zero["settled_abs"] is True


def test_entering_the_band_only_at_the_last_sample_counts_as_settled_there():
    t = np.arange(5.0)
    e = np.array([1.0, 0.5, 0.5, 0.5, 0.0])
    assert M.settling_time(t, e, 0.1) == 4.0
    e[-1] = 0.5
    assert M.settling_time(t, e, 0.1) == math.inf


def test_torque_metrics_closed_forms():
    dt = 0.01
    t = np.arange(1000) * dt
    const = np.full_like(t, 3.0)
    assert M.control_energy(t, const) == pytest.approx(9.0 * 10.0)
    assert M.torque_variation(t, const) == 0.0
    assert M.hf_power_share(t, const) == 0.0
    assert M.peak_torque(-const) == 3.0
    alternating = np.where(np.arange(t.size) % 2 == 0, 1.0, -1.0)  # the Nyquist frequency
    assert M.torque_variation(t, alternating) == pytest.approx(2.0 * 999 / 10.0)
    assert M.hf_power_share(t, alternating, cutoff=10.0) == pytest.approx(1.0)
    slow = np.sin(2 * np.pi * 1.0 * t)
    assert M.hf_power_share(t, slow, cutoff=10.0) < 1e-20
    mixed = slow + 0.5 * np.sin(2 * np.pi * 20.0 * t)
    assert M.hf_power_share(t, mixed, cutoff=10.0) == pytest.approx(0.25 / 1.25, rel=1e-9)
    tau = np.array([1.0, 2.0, -2.0, 0.5])
    assert M.saturation_fraction(tau, 2.0) == 0.5


def test_spectral_smoothness_closed_forms():
    """CAPS's Sm = Σ A_i f_i / f_s over the one-sided amplitudes A_i (Mysore et al., 2021)."""
    n, dt = 1000, 0.01  # f_s = 100 Hz, bins every 0.1 Hz
    t = np.arange(n) * dt
    # a sinusoid on a bin: amplitude times frequency in units of f_s (offset, phase: no effect)
    tone = 3.0 * np.sin(2 * np.pi * 2.0 * t + 0.7) + 5.0
    assert M.spectral_smoothness(tone) == pytest.approx(3.0 * 2.0 / 100.0, rel=1e-12)
    two = np.cos(2 * np.pi * 1.0 * t) + 0.5 * np.sin(2 * np.pi * 20.0 * t)
    assert M.spectral_smoothness(two) == pytest.approx((1.0 + 0.5 * 20.0) / 100.0, rel=1e-12)
    alternating = np.where(np.arange(n) % 2 == 0, 2.0, -2.0)  # the Nyquist bin, counted once
    assert M.spectral_smoothness(alternating) == pytest.approx(1.0, rel=1e-12)
    assert M.spectral_smoothness(np.full(n, 3.0)) == 0.0
    assert M.spectral_smoothness([4.0]) == 0.0
    # homogeneous of degree 1, blind to offsets
    rng = np.random.default_rng(3)
    noise = rng.normal(size=n)
    base = M.spectral_smoothness(noise)
    assert base > 0
    assert M.spectral_smoothness(-2.5 * noise + 7.0) == pytest.approx(2.5 * base, rel=1e-12)
    # the same 1 Hz torque sampled twice as fast scores half (Sm is per unit of f_s)
    fine = np.arange(2 * n) * dt / 2
    assert M.spectral_smoothness(np.sin(2 * np.pi * fine)) == pytest.approx(0.005, rel=1e-12)


@pytest.mark.parametrize("n", [999, 1000])
def test_spectral_smoothness_matches_scipy_periodogram(n):
    """Amplitudes from SciPy's one-sided power spectrum: A = √(2P) (√P at Nyquist), any n."""
    from scipy.signal import periodogram

    fs = 50.0
    x = np.random.default_rng(n).normal(size=n).cumsum()  # a random walk: all frequencies
    f, power = periodogram(x, fs=fs, detrend=False, scaling="spectrum")
    amplitude = np.sqrt(2.0 * power)
    if n % 2 == 0:
        amplitude[-1] = np.sqrt(power[-1])
    expected = np.sum(amplitude * f) / fs
    assert M.spectral_smoothness(x) == pytest.approx(expected, rel=1e-10)


def test_spectral_smoothness_in_the_batch_equals_one_row_at_a_time():
    t = np.arange(400) * 0.01
    rng = np.random.default_rng(4)
    tau = rng.normal(size=(7, t.size)).cumsum(axis=1)
    e = np.exp(-t) * np.ones((7, 1))
    batch = M.batch_joint_metrics(t, e, tau)["spectral_smoothness"]
    assert batch.shape == (7,)
    for i in range(7):
        assert batch[i] == M.spectral_smoothness(tau[i])
        assert M.joint_metrics(t, e[i], tau[i])["spectral_smoothness"] == batch[i]
    assert M.METRIC_UNITS["spectral_smoothness"] == "N·m"
    with pytest.raises(ValueError, match="tau must be a 1-D array"):
        M.spectral_smoothness(tau)
    with pytest.raises(ValueError, match="tau must have at least one sample"):
        M.spectral_smoothness([])


def test_episode_metrics_per_joint_and_bad_input():
    t = np.linspace(0, 1, 11)
    e = np.column_stack([np.exp(-t), 2 * np.exp(-t)])
    out = M.episode_metrics(t, e, np.zeros_like(e), max_torque=(1.0, 1.0))
    assert len(out) == 2
    assert out[1]["iae"] == pytest.approx(2 * out[0]["iae"])
    with pytest.raises(ValueError, match="same length"):
        M.iae(t, e[:-1, 0])
    with pytest.raises(ValueError, match="strictly increasing"):
        M.iae(t[::-1], e[:, 0])
    with pytest.raises(ValueError, match="band"):
        M.settling_time(t, e[:, 0], 0.0)
    with pytest.raises(ValueError, match="shape"):
        M.episode_metrics(t, e[:, 0], e[:, 0])
    with pytest.raises(ValueError, match="tail"):
        M.steady_state_error(t, e[:, 0], tail=0.0)
