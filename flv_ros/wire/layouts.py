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
from operator import itemgetter
from typing import Any

import numpy as np

from flv_ros.core.estimator import EstimatorOutput
from flv_ros.core.plant import I_DELTA, I_DRATE, I_G, I_GDOT, I_Q, I_THETA, NX, PlantTruth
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


def finite(d: np.ndarray) -> bool:
    """``np.isfinite(d).all()``, at half the cost (the reduction's call is the dearer part)."""
    return b"\x00" not in np.isfinite(d).tobytes()


def array_problem(msg: Any, size: int) -> str:
    """Why a sample array (a message or its data) is unusable: ``shape`` (wrong length),
    ``nonfinite`` (NaN/Inf in the header or the values), or ``""`` when well formed."""
    d = array_data(msg)
    if d.size != size:
        return "shape"
    if not finite(d):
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


def _truth_sources() -> tuple[list[int], np.ndarray]:
    """Where each value of the truth's data comes from, as indices into its sources
    ``[t, k, flight_time, state (2, NX; the plant's layout), omega (2, 3), sigma (2, 3),
    wind (2)]`` flattened, and the data indices of the state's 2 NX values."""
    state_col = {"alpha": 0, "q": I_Q, "theta": I_THETA, "delta": I_DELTA,
                 "delta_rate": I_DRATE}
    for j in range(3):
        state_col[f"g{j + 1}"] = I_G.start + j
        state_col[f"g{j + 1}_dot"] = I_GDOT.start + j
    rest = TRUTH_OFFSET + 2 * NX  # omega, sigma, wind after the header and the state
    order = list(range(TRUTH_OFFSET))
    for p in range(2):
        for f in TRUTH_FIELDS:
            if f in state_col:
                order.append(TRUTH_OFFSET + p * NX + state_col[f])
            elif f == "wind":
                order.append(rest + 12 + p)
            else:  # omega1..3, sigma1..3
                order.append(rest + 6 * f.startswith("sigma") + 3 * p + int(f[-1]) - 1)
    state_at = [order.index(TRUTH_OFFSET + i) for i in range(2 * NX)]
    return order, np.array(state_at, dtype=np.intp)  # as an array: indexing with a list is slower


_TRUTH_ORDER, _TRUTH_STATE_AT = _truth_sources()
_truth_gather = itemgetter(*_TRUTH_ORDER)


def truth_floats(truth: PlantTruth) -> tuple[float, ...]:
    """The ``/flv/plant/truth`` data of one tick as Python floats (layout:
    :data:`TRUTH_FIELDS`)."""
    return _truth_gather([float(truth.t), float(truth.k), float(truth.flight_time),
                          *truth.state.ravel().tolist(), *truth.omega.ravel().tolist(),
                          *truth.sigma.ravel().tolist(), *truth.wind.tolist()])


def truth_values(truth: PlantTruth) -> np.ndarray:
    """The ``/flv/plant/truth`` data of one tick (:func:`truth_floats` as an array)."""
    return np.array(truth_floats(truth))


def truth_from_message(msg: Any) -> PlantTruth:
    """Rebuild the :class:`PlantTruth` of a ``/flv/plant/truth`` message (or its data),
    bit for bit (omega, sigma and wind read-only views of the data, the state a copy)."""
    d = array_data(msg)
    if d.size != TRUTH_SIZE:
        raise ValueError(f"truth message has {d.size} values, expected {TRUTH_SIZE}")
    if d.flags.writeable:  # a message's own buffer: copy (a decoded one is read-only)
        d = d.copy()
        d.flags.writeable = False
    a = d[TRUTH_OFFSET:].reshape(2, NF_TRUTH)
    return PlantTruth.from_state(int(d[1]), float(d[0]), float(d[2]), d[_TRUTH_STATE_AT],
                                 a[:, 9:12], a[:, 12:15], a[:, 17])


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
    p, y = outs  # the order of ESTIMATE_QUANTITIES
    np.concatenate((p.omega_hat, p.omega_subband, p.amplitude, p.snr_db, p.lock, p.acquired,
                    y.omega_hat, y.omega_subband, y.amplitude, y.snr_db, y.lock, y.acquired),
                   out=out[ESTIMATE_OFFSET:])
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


def estimate_check(d: np.ndarray, rate_hz: float,
                   size: int = ESTIMATE_SIZE) -> tuple[str, int]:
    """(:func:`estimate_problem`, the estimate's tick or -1 if it has a problem)."""
    if d.size != size:
        return "shape", -1
    if not finite(d):
        return "nonfinite", -1
    k = estimate_tick(d, rate_hz)
    if k < 0 or d[0] != tick_time(k, rate_hz):
        return "shape", -1
    return "", k


def estimate_problem(d: np.ndarray, rate_hz: float, size: int = ESTIMATE_SIZE) -> str:
    """Why an estimate's data is unusable: ``shape`` (not ``size`` values, or ``t`` not the
    time of a tick), ``nonfinite``, or ``""``."""
    return estimate_check(d, rate_hz, size)[0]


def estimate_digest_of(k: int, d: np.ndarray) -> int:
    """The digest of tick ``k``'s estimate data ``d``, carried by /flv/estimator/tick:
    :func:`flv_ros.wire.digest.estimate_digest` of (k, t, the 36 values)."""
    return estimate_digest(int(k), float(d[0]), d[ESTIMATE_OFFSET:])


_HALF = np.float64(0.5)  # a numpy scalar: the compare skips converting a Python float


def estimator_outputs_from(msg: Any) -> list[EstimatorOutput]:
    """Rebuild both planes' :class:`EstimatorOutput` (read-only arrays, ``rejected`` 0:
    the count is on /diagnostics), bit for bit, from an estimate (message or data)."""
    d = array_data(msg)
    if d.size != ESTIMATE_SIZE:
        raise ValueError(f"estimate message has {d.size} values, expected {ESTIMATE_SIZE}")
    if d.flags.writeable:  # a message's own buffer: copy (a decoded one is read-only)
        d = d.copy()
        d.flags.writeable = False
    v = d[ESTIMATE_OFFSET:]
    flags = v > _HALF  # every value (one contiguous compare); lock and acquired used
    flags.flags.writeable = False
    # rows of ESTIMATE_QUANTITIES: omega_hat, omega_subband, amplitude, snr_db, lock, acquired
    a, f = v.reshape(-1, 3), flags.reshape(-1, 3)
    return [EstimatorOutput(a[j], a[j + 2], f[j + 4], a[j + 3], 0, a[j + 1], f[j + 5])
            for j in (0, len(ESTIMATE_QUANTITIES))]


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


def frequency_in_use_floats(k: int, t: float,
                            omega_used: Sequence[np.ndarray]) -> list[float]:
    """The ``/flv/controller/frequency_in_use`` data of tick ``k`` as Python floats
    (``omega_used``: per plane the (3,) frequencies, NaN = off, as
    :meth:`VibrationControl.frequency_in_use`)."""
    w = np.asarray(omega_used, dtype=float).reshape(2 * NF_FREQUENCY_IN_USE).tolist()
    return [float(t), float(k), *[x if math.isfinite(x) else 0.0 for x in w]]


def frequency_in_use_values(k: int, t: float, omega_used: Sequence[np.ndarray]) -> np.ndarray:
    """:func:`frequency_in_use_floats` as an array."""
    return np.array(frequency_in_use_floats(k, t, omega_used))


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
