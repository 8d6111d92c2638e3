"""Array layouts of the bundled topics (``std_msgs/Float64MultiArray``).

The topics that carry many values per tick (plant truth, estimator output, the
controller's frequencies in use) are float64 arrays with a (plane, field) layout: the
first ``data_offset`` values are the sample header (time t_k in s and tick k as float64,
exact below 2**53), then ``data[offset + plane * n_fields + field]``.  Everything is
float64 and copied verbatim, so a value survives a message round trip bit for bit.

The estimate carries physical values only: its header is t_k alone, its (plane,
quantity, mode) dimensions are labelled; the layouts of bags recorded before (layout
versions 2 and 1) are :mod:`flv_ros.wire.legacy`'s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from flv_ros.core.estimator import EstimatorOutput
from flv_ros.core.plant import PlantTruth
from flv_ros.wire.digest import estimate_digest
from flv_ros.wire.topics import TOPIC_ESTIMATE, TOPIC_FREQUENCY_IN_USE, TOPIC_TRUTH, tick_time


@dataclass(frozen=True)
class ArrayLayout:
    """A ``MultiArrayLayout`` as plain data: dims (label, size, stride) and data offset."""

    dims: tuple[tuple[str, int, int], ...]
    data_offset: int


def plane_layout(header: Sequence[str], fields: Sequence[str]) -> ArrayLayout:
    """The (plane, field) layout of ``fields`` per plane after the ``header`` values,
    each dimension labelled with its entries (``"name unit"``), so ``ros2 topic echo``
    reads without a document: ``plane [pitch, yaw] (data[0:n] = ...)``, ``field [...]``."""
    n, off = len(fields), len(header)
    return ArrayLayout(((f"plane [pitch, yaw] (data[0:{off}] = {', '.join(header)})", 2, 2 * n),
                        (f"field [{', '.join(fields)}]", n, n)), off)


def array_data(msg: Any) -> np.ndarray:
    """The float64 data of a ``Float64MultiArray`` message (or the array itself)."""
    if isinstance(msg, np.ndarray):
        return msg
    d = msg.data
    if hasattr(d, "typecode"):  # array.array('d'): rclpy's own buffer
        return np.frombuffer(d, dtype=np.float64)
    return np.asarray(d, dtype=float)


def array_problem(msg: Any, size: int) -> str:
    """Why a sample array (a message or its data) is unusable: ``shape`` (wrong length),
    ``nonfinite`` (NaN/Inf in the header or the values), or ``""`` when well formed."""
    d = array_data(msg)
    if d.size != size:
        return "shape"
    if not np.isfinite(d).all():
        return "nonfinite"
    t, k = d[0], d[1]
    if k != math.floor(k) or k < 0 or t < 0:
        return "shape"
    return ""


# ------------------------------------------------------------------ plant truth
# /flv/plant/truth: data[0:TRUTH_OFFSET] is the sample header (t_k s, k, flight time s);
# then a (plane, field) array, fields TRUTH_FIELDS.
TRUTH_HEADER = ("t", "k", "flight_time")
TRUTH_FIELDS = (
    "alpha", "q", "theta", "g1", "g2", "g3", "g1_dot", "g2_dot", "g3_dot",
    "omega1", "omega2", "omega3", "sigma1", "sigma2", "sigma3", "delta", "delta_rate", "wind",
)
TRUTH_OFFSET = len(TRUTH_HEADER)
NF_TRUTH = len(TRUTH_FIELDS)
TRUTH_SIZE = TRUTH_OFFSET + 2 * NF_TRUTH
TRUTH_UNITS = ("rad", "rad/s", "rad", "m", "m", "m", "m/s", "m/s", "m/s", "rad/s", "rad/s",
               "rad/s", "rad/m", "rad/m", "rad/m", "rad", "rad/s", "rad")
TRUTH_LAYOUT = plane_layout(("t_k s", "k", "flight_time s"),
                            [f"{f} {u}" for f, u in zip(TRUTH_FIELDS, TRUTH_UNITS, strict=True)])


def truth_values(truth: PlantTruth) -> np.ndarray:
    """The ``/flv/plant/truth`` data of one tick (layout: :data:`TRUTH_FIELDS`)."""
    out = np.empty(TRUTH_SIZE)
    out[0:TRUTH_OFFSET] = (float(truth.t), float(truth.k), float(truth.flight_time))
    rows = out[TRUTH_OFFSET:].reshape(2, NF_TRUTH)
    rows[:, 0:3] = truth.rigid
    rows[:, 3:6] = truth.g
    rows[:, 6:9] = truth.g_dot
    rows[:, 9:12] = truth.omega
    rows[:, 12:15] = truth.sigma
    rows[:, 15] = truth.delta
    rows[:, 16] = truth.delta_rate
    rows[:, 17] = truth.wind
    return out


def truth_from_message(msg: Any) -> PlantTruth:
    """Rebuild the :class:`PlantTruth` of a ``/flv/plant/truth`` message (or its data),
    bit for bit."""
    d = array_data(msg)
    if d.size != TRUTH_SIZE:
        raise ValueError(f"truth message has {d.size} values, expected {TRUTH_SIZE}")
    a = d[TRUTH_OFFSET:].reshape(2, NF_TRUTH)
    return PlantTruth(
        k=int(d[1]), t=float(d[0]), flight_time=float(d[2]),
        rigid=a[:, 0:3].copy(), g=a[:, 3:6].copy(), g_dot=a[:, 6:9].copy(),
        omega=a[:, 9:12].copy(), sigma=a[:, 12:15].copy(),
        delta=a[:, 15].copy(), delta_rate=a[:, 16].copy(), wind=a[:, 17].copy(),
    )


# ------------------------------------------------------------------ estimator
# /flv/estimator/modes: data[0] = t_k (s) of the tick; then a (plane, quantity, mode)
# array of physical values only, each dimension labelled with its entries and units, so
# ``ros2 topic echo`` reads without a document.  The tick is round(t_k rate_hz); the
# digest that binds the message to the estimator travels on /flv/estimator/tick
# (:mod:`flv_ros.wire.markers`).  Bags of layout version 2 (4 quantities: the sub-band
# omega_hat, amplitude, snr_db, lock) and 1 (digest at data[2], 13 fields per plane):
# :mod:`flv_ros.wire.legacy`.
ESTIMATE_HEADER = ("t",)
# omega_hat: the estimator's tracked frequency (the one the proposed control acts at);
# omega_subband: the sub-band estimate under it; acquired: the tracker has a first lock
ESTIMATE_QUANTITIES = ("omega_hat", "omega_subband", "amplitude", "snr_db", "lock",
                       "acquired")
ESTIMATE_FIELDS = tuple(f"{q}{j}" for q in ESTIMATE_QUANTITIES for j in (1, 2, 3))
ESTIMATE_OFFSET = len(ESTIMATE_HEADER)
NF_ESTIMATE = len(ESTIMATE_FIELDS)
ESTIMATE_SIZE = ESTIMATE_OFFSET + 2 * NF_ESTIMATE
ESTIMATE_LAYOUT = ArrayLayout((
    ("plane [pitch, yaw] (data[0] = t_k, s)", 2, 2 * NF_ESTIMATE),
    ("quantity [omega_hat rad/s (tracked), omega_subband rad/s, amplitude rad/s, "
     "snr_db dB, lock 1/0, acquired 1/0]", len(ESTIMATE_QUANTITIES), NF_ESTIMATE),
    ("mode [1, 2, 3]", 3, 3),
), ESTIMATE_OFFSET)


def estimate_slice(quantity: str) -> slice:
    """The 3 modes of ``quantity`` (one of :data:`ESTIMATE_QUANTITIES`) within a plane."""
    i = 3 * ESTIMATE_QUANTITIES.index(quantity)
    return slice(i, i + 3)


def estimate_values(sample_t: float, outs: Sequence[EstimatorOutput]) -> np.ndarray:
    """The ``/flv/estimator/modes`` data of both planes' tracked estimates (the estimation
    stage's outputs) for the tick of time ``sample_t``: ``[t, (omega_hat, omega_subband,
    amplitude, snr_db, lock, acquired) x 3 modes per plane]``."""
    out = np.empty(ESTIMATE_SIZE)
    out[0] = float(sample_t)
    a = out[ESTIMATE_OFFSET:].reshape(2, len(ESTIMATE_QUANTITIES), 3)
    for i, o in enumerate(outs):  # the order of ESTIMATE_QUANTITIES
        a[i] = (o.omega_hat, o.omega_subband, o.amplitude, o.snr_db, o.lock, o.acquired)
    return out


def fill_estimate_series(result: Any, e: np.ndarray) -> None:
    """Set a run's estimate series (``omega_hat``, ``omega_subband``, ``amplitude``,
    ``lock``, ``acquired``, each (n, 2, 3)) from its estimates ``e`` (n, 2, NF_ESTIMATE)."""
    for q in ("omega_hat", "omega_subband", "amplitude"):
        setattr(result, q, e[:, :, estimate_slice(q)].copy())
    for q in ("lock", "acquired"):
        setattr(result, q, e[:, :, estimate_slice(q)] > 0.5)


def estimate_tick(d: np.ndarray, rate_hz: float) -> int:
    """Tick of an estimate's data: ``round(t_k rate_hz)`` (-1 if ``t`` is not finite or
    negative)."""
    t = float(d[0])
    return int(round(t * rate_hz)) if math.isfinite(t) and t >= 0 else -1


def estimate_problem(d: np.ndarray, rate_hz: float, size: int = ESTIMATE_SIZE) -> str:
    """Why an estimate's data is unusable: ``shape`` (not ``size`` values, or ``t`` not the
    time of a tick), ``nonfinite``, or ``""``."""
    if d.size != size:
        return "shape"
    if not np.isfinite(d).all():
        return "nonfinite"
    k = estimate_tick(d, rate_hz)
    if k < 0 or d[0] != tick_time(k, rate_hz):
        return "shape"
    return ""


def estimate_digest_of(k: int, d: np.ndarray) -> int:
    """The digest of tick ``k``'s estimate data ``d``, carried by /flv/estimator/tick:
    :func:`flv_ros.wire.digest.estimate_digest` of (k, t, the 36 values)."""
    return estimate_digest(int(k), float(d[0]), d[ESTIMATE_OFFSET:])


def estimator_outputs_from(msg: Any) -> list[EstimatorOutput]:
    """Rebuild both planes' :class:`EstimatorOutput` (read-only arrays, ``rejected`` 0:
    the count is on /diagnostics), bit for bit, from an estimate (message or data)."""
    d = array_data(msg)
    if d.size != ESTIMATE_SIZE:
        raise ValueError(f"estimate message has {d.size} values, expected {ESTIMATE_SIZE}")
    if d.flags.writeable:  # a message's own buffer: copy (a decoded one is read-only)
        d = d.copy()
        d.flags.writeable = False
    # rows of ESTIMATE_QUANTITIES: omega_hat, omega_subband, amplitude, snr_db, lock, acquired
    a = d[ESTIMATE_OFFSET:].reshape(2, len(ESTIMATE_QUANTITIES), 3)
    flags = a[:, 4:6] > 0.5  # (plane, lock/acquired, mode)
    flags.flags.writeable = False
    return [EstimatorOutput(a[i, 0], a[i, 2], flags[i, 0], a[i, 3], 0, a[i, 1], flags[i, 1])
            for i in (0, 1)]


# ------------------------------------------------------------------ controller frequency
# /flv/controller/frequency_in_use: published by the controller in ``proposed`` mode, one
# per command.  data[0:2] = (t_k s, k); then a (plane, mode) array of the frequency each
# vibration component acts at (rad/s), 0.0 where the component is off (NaN would make
# the message non-finite, which the bag scoring drops).  This is the eps of the L1 check
# (``used_freq_error_rel``).
FREQUENCY_IN_USE_HEADER = ("t", "k")
FREQUENCY_IN_USE_FIELDS = ("omega_used1", "omega_used2", "omega_used3")
FREQUENCY_IN_USE_OFFSET = len(FREQUENCY_IN_USE_HEADER)
NF_FREQUENCY_IN_USE = len(FREQUENCY_IN_USE_FIELDS)
FREQUENCY_IN_USE_SIZE = FREQUENCY_IN_USE_OFFSET + 2 * NF_FREQUENCY_IN_USE
FREQUENCY_IN_USE_LAYOUT = plane_layout(
    ("t_k s", "k"), [f"{f} rad/s (0: off)" for f in FREQUENCY_IN_USE_FIELDS])


def frequency_in_use_values(k: int, t: float, omega_used: Sequence[np.ndarray]) -> np.ndarray:
    """The ``/flv/controller/frequency_in_use`` data of tick ``k`` (``omega_used``: per
    plane the (3,) frequencies, NaN = off, as :meth:`VibrationControl.frequency_in_use`)."""
    out = np.empty(FREQUENCY_IN_USE_SIZE)
    out[0], out[1] = float(t), float(k)
    w = np.asarray(omega_used, dtype=float).reshape(2, NF_FREQUENCY_IN_USE)
    out[FREQUENCY_IN_USE_OFFSET:] = np.where(np.isfinite(w), w, 0.0).ravel()
    return out


def frequency_in_use_from(values: np.ndarray) -> np.ndarray:
    """(n, 2, 3) frequencies in use from (n, FREQUENCY_IN_USE_SIZE) data rows, NaN = off."""
    v = np.asarray(values, dtype=float)[:, FREQUENCY_IN_USE_OFFSET:]
    v = v.reshape(-1, 2, NF_FREQUENCY_IN_USE)
    return np.where(v > 0.0, v, np.nan)


# the array topics' column names (CSV export, bag reading): header, then plane.field
ARRAY_LAYOUTS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    TOPIC_TRUTH: (TRUTH_HEADER, TRUTH_FIELDS),
    TOPIC_ESTIMATE: (ESTIMATE_HEADER, ESTIMATE_FIELDS),
    TOPIC_FREQUENCY_IN_USE: (FREQUENCY_IN_USE_HEADER, FREQUENCY_IN_USE_FIELDS),
}
