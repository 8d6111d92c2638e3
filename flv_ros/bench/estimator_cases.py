"""Signals of the estimator benchmark (``scripts/bench estimator``, :mod:`flv_ros.bench.estimator`).

The tone table's synthetic cases with their scoring windows, the closed-loop recordings
(offline ``flv-ros sim``, mode none, with and without a white dither on the command), an
open-loop input-output record, and the frozen closed-loop pole frequencies the
output-only estimators see in closed loop.  Each case is ``(name, TestSignal, spec)``:
``spec["steady"]`` the boolean mask of the steady window, plus ``"event"`` (s),
``"track"`` (mask), ``"absent"`` (mode index) or ``"delta"`` (the command) where they
apply.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from flv_ros.core.signals import TestSignal, modal_signal


def cases(fs: float = 500.0) -> list[tuple[str, TestSignal, dict]]:
    """The benchmark signals with their scoring windows."""
    out = []
    for snr in (20, 10, 6, 3, 0):
        s = modal_signal(fs=fs, duration=8.0, snr_db=snr, seed=snr + 100)
        out.append((f"3 modes {snr} dB", s, {"steady": s.t >= 4.0}))
    s = modal_signal(fs=fs, duration=6.0, snr_db=20, seed=7, onset=1.0)
    out.append(("onset at 1 s, 20 dB", s, {"steady": s.t >= 3.0, "event": 1.0}))
    s = modal_signal(fs=fs, duration=10.0, snr_db=20, seed=8, step_time=5.0)
    out.append(("step +10 %, 20 dB", s, {"steady": (s.t >= 2.0) & (s.t < 5.0), "event": 5.0}))
    s = modal_signal(fs=fs, duration=16.0, snr_db=20, seed=9, drift_start=3.0)
    out.append(("drift +20 %/10 s, 20 dB", s,
                {"steady": s.t >= 14.0, "track": (s.t >= 4.0) & (s.t <= 13.0)}))
    s = modal_signal(fs=fs, duration=8.0, snr_db=20, seed=10, absent=[1])
    out.append(("mode 2 absent, 20 dB", s, {"steady": s.t >= 4.0, "absent": 1}))
    return out


def closed_loop_case(duration: float = 12.0) -> tuple[str, TestSignal, dict] | None:
    """Pitch INS rate of an offline closed-loop run (no vibration control), or None.

    The spec holds the pitch command (``"delta"``) and the flight time (``"flight_time"``).
    """
    try:
        from flv_ros.core.closed_loop import simulate
        from flv_ros.core.scenario import load_scenario
        from flv_ros.core.vehicle import load_vehicle
    except ImportError:
        return None
    vehicle = load_vehicle()
    scenario = load_scenario(vehicle=vehicle)
    res = simulate(vehicle, scenario, mode="none", duration=duration)
    q = np.asarray(res.ins_rate[:, 0], dtype=float)
    truth = np.asarray(res.truth_omega[:, 0, :], dtype=float)
    sig = TestSignal(t=np.asarray(res.t), q=q, omega=truth, amplitude=np.zeros_like(truth),
                     sigma=float("nan"), fs=float(res.rate_hz))
    return ("closed loop (flv-ros sim, pitch)", sig,
            {"steady": sig.t >= duration / 2, "delta": np.asarray(res.command[:, 0], dtype=float),
             "flight_time": np.asarray(res.flight_time, dtype=float)})


def closed_loop_dither_case(dither: float = 2e-3, duration: float = 12.0,
                            seed: int = 3) -> tuple[str, TestSignal, dict]:
    """The closed-loop run of :func:`closed_loop_case` with white noise of RMS ``dither``
    (rad) added to the pitch command (the same plant, INS and controller classes as
    :func:`flv_ros.core.closed_loop.simulate`, with ``dither=0`` the same recording)."""
    from flv_ros.core.controller import Controller
    from flv_ros.core.ins import Ins
    from flv_ros.core.plant import Plant
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle

    vehicle = load_vehicle()
    sc = load_scenario(vehicle=vehicle)
    rate = sc.rate_hz
    n = int(round(duration * rate))
    plant = Plant(vehicle, sc)
    ins = Ins(sc.sensor, seed=sc.seed, faults=sc.faults)
    ctrl = Controller(vehicle, sc, mode="none")
    rng = np.random.default_rng(seed)
    q, u_rec, truth = np.empty(n), np.empty(n), np.empty((n, 3))
    tr = plant.truth()
    for k in range(n):
        y = ins.measure(tr)
        u = np.array(ctrl.command(y, None, k=k), dtype=float)
        u[0] += dither * rng.standard_normal()
        q[k] = np.nan if y is None else y.rate[0]
        u_rec[k] = u[0]
        truth[k] = tr.omega[0]
        tr = plant.step(u)
    t = np.arange(n) / rate
    sig = TestSignal(t=t, q=q, omega=truth, amplitude=np.zeros_like(truth),
                     sigma=float("nan"), fs=float(rate))
    return (f"closed loop + {1e3 * dither:g} mrad dither", sig,
            {"steady": t >= duration / 2, "delta": u_rec})


def io_case(fs: float = 500.0, duration: float = 8.0, snr_db: float = 20.0, seed: int = 1,
            delay_s: float = 0.02) -> tuple[str, TestSignal, dict]:
    """Open-loop input-output record: modes ``omega_j`` (18, 46, 94 rad/s, zeta 0.005,
    0.008, 0.01), each ``s/(s^2 + 2 zeta_j omega_j s + omega_j^2)`` (zero-order hold)
    driven by one known white input ``u`` delayed by ``delay_s``, scaled to unit RMS per
    mode, plus white noise at ``snr_db`` per mode (SNR = 1/sigma^2).  Truth: the damped
    frequency ``omega_j sqrt(1 - zeta_j^2)`` of the pole pair."""
    from scipy import signal as sps

    rng = np.random.default_rng(seed)
    n = int(round(duration * fs))
    w0 = np.array([18.0, 46.0, 94.0])
    zeta = np.array([0.005, 0.008, 0.01])
    u = rng.standard_normal(n)
    nd = int(round(delay_s * fs))
    ud = np.concatenate([np.zeros(nd), u[:n - nd]])
    q = np.zeros(n)
    for w, z in zip(w0, zeta, strict=True):
        b, a, _ = sps.cont2discrete(([1.0, 0.0], [1.0, 2.0 * z * w, w * w]), 1.0 / fs,
                                    method="zoh")
        y = sps.lfilter(np.ravel(b), a, ud)
        q += y / np.std(y[n // 2:])
    q += math.sqrt(10.0 ** (-snr_db / 10.0)) * rng.standard_normal(n)
    t = np.arange(n) / fs
    truth = np.tile(w0 * np.sqrt(1.0 - zeta**2), (n, 1))
    sig = TestSignal(t=t, q=q, omega=truth, amplitude=np.ones_like(truth),
                     sigma=float("nan"), fs=fs)
    return (f"open-loop I/O, {snr_db:g} dB", sig, {"steady": t >= duration / 2, "delta": u})


def closed_loop_poles(flight_time: Sequence[float] | np.ndarray, *,
                      mode: str = "none") -> np.ndarray:
    """Bending pole frequencies |s| of the frozen linear closed loop (``mode``, pitch) at
    each flight time, rad/s, shape (n, 3): the pole nearest to each open-loop omega_j."""
    from flv_ros.core.linear_loop import frozen_loop
    from flv_ros.core.vehicle import load_vehicle

    vehicle = load_vehicle()
    out = []
    for ft in np.atleast_1d(np.asarray(flight_time, dtype=float)):
        fl = frozen_loop(vehicle, float(ft), mode)
        z = np.linalg.eigvals(fl.closed().A).astype(complex)
        z = z[np.abs(z) > 1e-12]
        s = np.log(z) * (1.0 / fl.dt)
        s = s[s.imag > 1.0]
        out.append([float(np.abs(s[np.argmin(np.abs(np.abs(s) - w))])) for w in fl.model.omega])
    return np.array(out)
