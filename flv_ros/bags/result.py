"""A recorded run rebuilt into the core's :class:`~flv_ros.core.closed_loop.SimResult`.

The bag's truth and measured topics (layouts of :mod:`flv_ros.wire.layouts`, the
contract ``msg_schemas/topics.yaml``) are aligned on the sample tick (header stamp, or
the tick carried in the array messages; per-tick messages by the consumers' rules of the
bag's layout version, :mod:`flv_ros.bags.verified`), and the run's scenario comes from
the bag's run info, so :func:`flv_ros.tools.summary.summarize` scores a bag with the
same code, and to the same values, as ``flv-ros sim`` scores the offline loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flv_ros import wire as m
from flv_ros.bags import verified
from flv_ros.bags.reader import BagData, read_bag
from flv_ros.bags.runinfo import vehicle_and_scenario
from flv_ros.bags.verified import array_rows, by_tick
from flv_ros.core.closed_loop import DIVERGED_RATE, SimResult
from flv_ros.core.controller import acts_at_frequencies
from flv_ros.core.scenario import Scenario
from flv_ros.core.vehicle import Vehicle


@dataclass
class BagRun:
    """A bag's run: the rebuilt result, its scenario and vehicle, and the bag."""

    result: SimResult
    scenario: Scenario
    vehicle: Vehicle | None
    bag: BagData
    info: dict[str, str]


def needs_estimator(mode: str) -> bool:
    """Whether ``flv-ros sim`` runs the estimator in ``mode`` (and so reports its errors)."""
    from flv_ros.core.controller import VIBRATION_MODES

    return bool(getattr(VIBRATION_MODES.get(mode), "needs_estimator", True))


def rebuild(bag: BagData, *, scenario: Scenario | None = None, mode: str | None = None,
            with_estimator: bool | None = None) -> BagRun:
    """The :class:`BagRun` of a bag recorded from the graph.

    Ticks 0..n-1 are those the plant published truth for; every other topic must hold
    each of them (a lost message is an error naming the topic and tick).  The estimator
    outputs are kept when the mode needs the estimator (``with_estimator=None``, as
    ``flv-ros sim`` does), and the controller's frequencies in use when the mode has them
    (bags recorded before ``/flv/controller/frequency_in_use`` have none), so the summary
    has the same keys as the offline one.

    Raises
    ------
    InputError
        If the bag lacks run info (and no ``scenario`` is given), a topic, or a tick.
    """
    info = bag.run_info()
    src = str(bag.path)
    if scenario is None:
        vehicle, scenario = vehicle_and_scenario(info, source=src)
    else:
        vehicle = None
    rate = float(info.get("rate_hz") or scenario.rate_hz)
    if rate != scenario.rate_hz:
        scenario = scenario.with_overrides(rate_hz=rate)
    width_t = m.TRUTH_OFFSET + 2 * m.NF_TRUTH
    truth_td = bag.require(m.TOPIC_TRUTH)
    truth = array_rows(truth_td, width_t)
    tick = truth[:, 1].astype(np.int64)
    n = int(tick.max()) + 1 if tick.size else 0
    truth = by_tick(tick, truth, n, m.TOPIC_TRUTH)

    def pairs(topic: str) -> np.ndarray:
        td = bag.require(topic)
        k = np.rint(td.stamp_ns * rate / 1e9).astype(np.int64)
        return by_tick(k, np.column_stack([td.fields["vector.y"], td.fields["vector.z"]]),
                       n, topic)

    command = verified.commands(bag, n, rate)
    markers = bag.topics.get(m.TOPIC_INS_TICK)
    if markers is not None and len(markers):
        ins_rate, ins_angle = verified.ins_per_tick(bag, n, rate)
    else:  # bags from before the INS tick marker
        ins_rate, ins_angle = pairs(m.TOPIC_INS_RATE), pairs(m.TOPIC_INS_ANGLE)
    a = truth[:, m.TRUTH_OFFSET:].reshape(n, 2, m.NF_TRUTH)
    sigma, g_dot = a[:, :, 12:15], a[:, :, 6:9]
    t = np.arange(n) / rate  # as the offline loop builds its time axis
    result = SimResult(
        mode=mode or info.get("vibration_control") or "unknown", rate_hz=rate, t=t,
        flight_time=truth[:, 2].copy(), rigid=a[:, :, 0:3].copy(), g=a[:, :, 3:6].copy(),
        g_dot=g_dot.copy(), delta=a[:, :, 15].copy(), command=command,
        theta_cmd=np.array([scenario.attitude_command(x) for x in t]).reshape(-1, 2),
        ins_rate=ins_rate, ins_angle=ins_angle,
        q_b=np.einsum("npj,npj->np", sigma, g_dot),
        truth_omega=a[:, :, 9:12].copy(), stable=True,
        counters=plant_counters(bag),
    )
    est = bag.topics.get(m.TOPIC_ESTIMATE)
    if with_estimator is None:
        with_estimator = needs_estimator(result.mode)
    if with_estimator and est is not None and len(est):
        e = verified.estimates(bag, n, rate)[:, m.ESTIMATE_OFFSET:].reshape(
            n, 2, m.NF_ESTIMATE)
        m.fill_estimate_series(result, e)
    used = bag.topics.get(m.TOPIC_FREQUENCY_IN_USE)
    if acts_at_frequencies(result.mode) and used is not None and len(used):
        rows = array_rows(used, m.FREQUENCY_IN_USE_SIZE)
        rows = by_tick(rows[:, 1].astype(np.int64), rows, n, m.TOPIC_FREQUENCY_IN_USE)
        result.omega_used = m.frequency_in_use_from(rows)
    q_r = result.rigid[:, :, 1]
    bad = np.flatnonzero(~(np.abs(q_r) < DIVERGED_RATE).all(axis=1))
    if bad.size:  # the offline loop stops at the first diverged tick, so does this
        _truncate(result, int(bad[0]) + 1)
        result.stable = False
    return BagRun(result=result, scenario=scenario, vehicle=vehicle, bag=bag, info=info)


def _truncate(res: SimResult, n: int) -> None:
    for name, v in vars(res).items():
        if isinstance(v, np.ndarray) and v.ndim >= 1:
            setattr(res, name, v[:n])


COUNTERS = ("command_clamps", "servo_clamps", "controller_rejected",
            "controller_degraded_ticks", "estimator_rejected")


def _counter(value: str):
    import json

    try:
        v = json.loads(value)
    except (json.JSONDecodeError, TypeError):
        return value
    return v


def plant_counters(bag: BagData) -> dict:
    """The run's counters (``SimResult.counters`` names) from the nodes' last
    ``/diagnostics`` values (ints, or JSON mappings of counts by reason)."""
    import json

    out: dict = {}
    diag = bag.topics.get("/diagnostics")
    for arr in (diag.messages or []) if diag is not None else []:
        for st in arr.status:
            if st.name.startswith("flv_ros: ") and st.name != "flv_ros: recorder":
                for kv in st.values:
                    if kv.key in COUNTERS:
                        out[kv.key] = _counter(kv.value)
    graph = json.loads(bag.custom_data.get("flv_ros.graph_diagnostics", "{}") or "{}")
    for values in graph.values():
        for key in COUNTERS:
            if key in values and key not in out:
                out[key] = _counter(values[key])
    return {k: out[k] for k in COUNTERS if k in out}


def load_run(path: str, **kwargs) -> BagRun:
    """Read and rebuild a bag in one call."""
    return rebuild(read_bag(path), **kwargs)
