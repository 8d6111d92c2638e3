"""Shared helpers of the wire and bag tests: estimates of the estimation stage on a noisy
plant, an in-memory bag of array topics, and the layout-version-2 view of an estimate."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def wire_estimates(n: int = 200) -> list[np.ndarray]:
    """Estimate data of ``n`` ticks of the estimators on a noisy plant (current layout)."""
    from flv_ros import wire as m
    from flv_ros.core.estimation import EstimationStage
    from flv_ros.core.ins import InsSample
    from flv_ros.core.plant import Plant
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle

    v = load_vehicle()
    s = load_scenario(vehicle=v)
    plant = Plant(v, s)
    stage = EstimationStage(v, s, s.rate_hz)
    rng = np.random.default_rng(2)
    out = []
    for k in range(n):  # ticks 0..n-1
        truth = plant.step(rng.normal(0, 1e-3, 2))
        rate = np.array([float(truth.rigid[i, 1]) + rng.normal(0, 1e-4) for i in (0, 1)])
        outs = stage.update(InsSample(k=k, t=m.tick_time(k, s.rate_hz), rate=rate,
                                      angle=np.zeros(2)), k=k)
        out.append(m.estimate_values(m.tick_time(k, s.rate_hz), outs))
    return out


def array_bag(topics: dict) -> object:
    """A :class:`BagData` of array topics: ``{topic: (msgtype, [data arrays])}``."""
    from flv_ros.bags.reader import BagData, TopicData

    out = {}
    for name, (msgtype, msgs) in topics.items():
        width = max(r.size for r in msgs)
        cols = np.full((len(msgs), width), np.nan)
        for i, r in enumerate(msgs):
            cols[i, :r.size] = r
        out[name] = TopicData(name=name, msgtype=msgtype, log_ns=np.arange(len(msgs)),
                              fields={f"data[{i}]": cols[:, i] for i in range(width)})
    return BagData(path=Path("mem"), storage="mcap", topics=out, custom_data={},
                   duration_ns=0, start_ns=0, message_count=0)


def estimate_as_v2(d):
    """A current ``/flv/estimator/modes`` data array as layout version 2 wrote it (t, then
    omega_hat (the sub-band's), amplitude, snr_db, lock per plane)."""
    import numpy as np

    from flv_ros import wire as m

    a = np.asarray(d, dtype=float)[m.ESTIMATE_OFFSET:].reshape(2, m.NF_ESTIMATE)
    return np.concatenate([np.asarray(d, dtype=float)[:1], np.concatenate(
        [a[:, m.estimate_slice(q)] for q in ("omega_subband", "amplitude", "snr_db", "lock")],
        axis=1).ravel()])


def estimate_read_as_v2(d):
    """What a version-2 bag's estimate (:func:`estimate_as_v2` of ``d``) reads as today:
    omega_hat and omega_subband the sub-band's, acquired 0."""
    from flv_ros.wire import legacy

    return legacy.v2_estimate_to_current(estimate_as_v2(d))
