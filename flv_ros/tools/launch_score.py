"""Scoring of a launched graph run: the plant's own record, capture completeness, timing.

The plant ends every run with one log line (``DONE_MARK``)::

    flv_ros: run complete: N ticks, counters {'tick': ..., 'commands': ..., ...}

the number of ticks it ran and its counters (commands used, ``late_commands``,
``overruns``, ...): a record that cannot lose samples, unlike a subscriber.  A captured
run is scored only when the capture holds all of it: the truth of each of the N ticks
(rows k = 0 .. N-1) and, in lockstep, the command answering each tick; otherwise
:class:`IncompleteRun` names the ticks captured against the ticks run (the launcher
exits 1, nothing is written).

Real time (no lockstep): the late share is ``late_commands / N`` (a tick whose command
had not arrived when it was due: one more tick of loop delay), and the sensor-to-command
latency of tick k is ``a_cmd(k) - a_ins(k)``, the arrival of the command stamped t_k
minus the arrival of the INS rate sample stamped t_k, both in the capture's clock;
``summary.json`` holds its percentiles (50, 90, 99, 99.9 %, max) in ms.
"""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any

import numpy as np

from flv_ros.core.errors import InputError

LATENCY_PERCENTILES = (50.0, 90.0, 99.0, 99.9)


class IncompleteRun(RuntimeError):
    """A capture that does not hold every tick the plant ran."""


def plant_record(done_line: str) -> tuple[int, dict[str, Any]]:
    """(ticks run, counters) from the plant's ``DONE_MARK`` line; (-1, {}) without one."""
    if ": " not in done_line or " ticks, counters " not in done_line:
        return -1, {}
    head, _, counters = done_line.partition(" ticks, counters ")
    try:
        ticks = int(head.rsplit(": ", 1)[1].split()[-1])
        values = ast.literal_eval(counters.strip())
    except (ValueError, SyntaxError, IndexError):
        return -1, {}
    return ticks, dict(values) if isinstance(values, dict) else {}


def check_complete(n_truth: int, commands: np.ndarray | None, ticks_run: int, *,
                   lockstep: bool) -> None:
    """Raise :class:`IncompleteRun` unless the capture holds every tick the plant ran.

    Parameters
    ----------
    n_truth : int
        Truth rows captured in sequence (ticks 0 .. n_truth-1).
    commands : (n, 2) array or None
        The captured command per tick (NaN: none); checked in lockstep only.
    ticks_run : int
        Ticks the plant ran (its own record); < 0 when the plant left no record.
    """
    if ticks_run < 0:
        raise IncompleteRun("the plant left no record of its run (no completion line): "
                            "cannot tell whether the capture is complete")
    if n_truth != ticks_run:
        raise IncompleteRun(f"capture incomplete: {n_truth} of {ticks_run} ticks captured "
                            f"(plant truth); not scoring a partial run")
    if lockstep and commands is not None:
        have = int(np.count_nonzero(np.isfinite(commands[:ticks_run, 0])))
        if have != ticks_run:
            raise IncompleteRun(f"capture incomplete: commands of {have} of {ticks_run} "
                                f"ticks captured; not scoring a partial run")


def latency_ms(capture: Any, rate_topic: str, command_topic: str) -> np.ndarray:
    """Sensor-to-command latency (ms) of every tick with both messages captured."""
    rates = dict(zip(capture.stamps_ns(rate_topic).tolist(), capture.arrival[rate_topic],
                     strict=True))
    lat = []
    for s, a in zip(capture.stamps_ns(command_topic).tolist(), capture.arrival[command_topic],
                    strict=True):
        if s in rates:
            lat.append(a - rates.pop(s))  # the first command of each stamp
    return np.asarray(lat, dtype=float) * 1e3


def timing_summary(counters: dict[str, Any], ticks: int, lat_ms: np.ndarray) -> dict[str, Any]:
    """Late share, overruns and latency percentiles of a real-time run."""
    late = int(counters.get("late_commands", 0))
    out: dict[str, Any] = {
        "ticks": int(ticks), "commands": int(counters.get("commands", 0)),
        "late_commands": late, "late_share": late / ticks if ticks > 0 else float("nan"),
        "overruns": int(counters.get("overruns", 0)),
        "latency_samples": int(lat_ms.size),
    }
    for q in LATENCY_PERCENTILES:
        key = f"latency_ms_p{q:g}".replace(".", "_")
        out[key] = float(np.percentile(lat_ms, q)) if lat_ms.size else None
    out["latency_ms_max"] = float(lat_ms.max()) if lat_ms.size else None
    return out


def write_summary(result: dict[str, Any], *, out: Path, timing: str, vibration_control: str,
                  vehicle: str | None, scenario: str | None, duration: float | None) -> dict:
    """Score a captured run like ``flv-ros sim`` into ``out/summary.json``.

    Raises
    ------
    IncompleteRun
        The capture misses ticks the plant ran (nothing is written).
    """
    from flv_ros import wire as m
    from flv_ros.tools.sim_cmd import load_inputs, save_timeseries, write_json
    from flv_ros.tools.summary import summarize

    graph, cap = result["graph"], result["capture"]
    if cap is None:
        raise IncompleteRun("the graph left no capture of its run: nothing to score")
    ticks, counters = plant_record(graph.done_line)
    _veh, scen = load_inputs(vehicle, scenario)
    if duration:
        scen = scen.with_overrides(duration_s=float(duration))
    if cap.rate_hz != scen.rate_hz:
        scen = scen.with_overrides(rate_hz=cap.rate_hz)
    lockstep = timing == "lockstep"
    res = cap.result(scen, vibration_control)
    check_complete(len(res.t), res.command, ticks, lockstep=lockstep)
    summary = summarize(res, scen)
    summary["graph"] = {"timing": timing, "processes": 1 if graph.compose else 4,
                        "wall_s": round(result.get("run_wall_s", float("nan")), 3),
                        "ticks": int(ticks), "ticks_captured": int(len(res.t))}
    if not lockstep:
        summary["graph"].update(timing_summary(
            counters, ticks, latency_ms(cap, m.TOPIC_INS_RATE, m.TOPIC_COMMAND)))
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the run folder: {exc}", source=str(out)) from exc
    save_timeseries(res, out / "timeseries.npz")
    write_json(out / "summary.json", summary)
    return summary
