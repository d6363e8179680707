"""One trial of a study: a headless flight, its seed, its identity, and what is kept of it.

A trial is an :class:`autopilot.sitl.headless.FlightCase` (everything that defines
the flight, its seed included) with the coordinates of the study's grid
point it belongs to.  Running it is :func:`autopilot.sitl.headless.fly` (or
:func:`~autopilot.sitl.headless.fly_traced` when the study keeps a trace): the
studies reuse that loop and its recovery criterion, they do not have one of
their own.

Seeds come from the study's base seed and the trial's *repeat* index through
:class:`numpy.random.SeedSequence` (``spawn_key=(repeat, stream)``), never
from the worker or the order in which trials finish: the same trial gives
the same flight on one core, on a process pool or on a Dask cluster.  The
repeat index (not the grid point) keys the seed on purpose: repeat ``r`` of
every grid point and every controller sees the same sensor noise and, in the
toss study, the same toss directions and times (common random numbers), so a
boundary between two angles or two controllers is not blurred by the noise
of different draws.

The trial id is a hash of everything that determines the flight (the case,
the point, what is kept, the vehicle's parameters): the key of the resume
store, stable when a sweep is widened.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, dataclass

import numpy as np

from autopilot.sitl.headless import FLIGHT_REVISION, FlightCase, FlightResult, FlightTrace, fly, fly_traced
from autopilot.sitl.interrupts import raise_if_interrupt
from sim.params import Vehicle

from . import interrupts

RECORDS = ("summary", "drift", "timing")

#: Result fields that are measured wall time: they differ from run to run, everything else does not.
TIMING_FIELDS = frozenset({
    "controller_us_median", "controller_us_p99", "estimator_us_median", "estimator_us_p99", "wall_s",
    "real_time_factor", "sample_us_median", "sample_us_p99", "sample_us_max", "controller_us_max",
    "deadline_miss_fraction", "load_average_1min",
})  # fmt: skip


def trial_seed(base_seed: int, repeat: int, stream: int = 0) -> int:
    """The 64-bit seed of stream ``stream`` of repeat ``repeat`` (``FlightCase.seed`` for stream 0).

    Parameters
    ----------
    base_seed : int
        The study's ``--seed``, >= 0.
    repeat : int
        The repeat index, >= 0.
    stream : int
        0: the flight's own generator (sensor noise, turbulence); 1: the toss schedule.
    """
    if base_seed < 0 or repeat < 0 or stream < 0:
        raise ValueError(f"base_seed, repeat, stream: must be >= 0, got {base_seed}, {repeat}, {stream}")
    ss = np.random.SeedSequence(int(base_seed), spawn_key=(int(repeat), int(stream)))
    return int(ss.generate_state(1, dtype=np.uint64)[0])


def vehicle_fingerprint(vehicle: Vehicle) -> str:
    """A short hash of every parameter of ``vehicle`` (frozen dataclasses: their repr is complete)."""
    return hashlib.sha256(repr(vehicle).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Trial:
    """One flight of a study.

    Attributes
    ----------
    trial_id : str
        Hash of what determines the flight (see :func:`make_trial`).
    study : str
        ``roa``, ``toss``, ``drift`` or ``cost``.
    index : int
        Position in the study's plan (report order only; it does not enter the seed).
    point : tuple of (name, value)
        The grid point: e.g. ``(("controller", "lqg"), ("roll0_deg", 30.0), ("repeat", 0))``.
    case : FlightCase
    record : {"summary", "drift", "timing"}
        What is kept: the flight's figures; plus the drift against time; plus per-sample cost percentiles.
    trace_every_s : float
        Sampling interval of the drift trace, s (``record="drift"``).
    """

    trial_id: str
    study: str
    index: int
    point: tuple
    case: FlightCase
    record: str = "summary"
    trace_every_s: float = 0.0

    @property
    def coords(self) -> dict:
        return dict(self.point)


#: FlightCase fields added after stores existed: left out of the id at their defaults, so old stores still resume.
_LATER_FIELDS = {"estimator_start": "truth", "attitude_tolerance_deg": 2.0, "yaw_tolerance_deg": 5.0,
                 "altitude_tolerance_m": 0.1, "plant_error": "none"}  # fmt: skip


def _case_key(case: FlightCase) -> dict:
    return {k: v for k, v in asdict(case).items() if not (k in _LATER_FIELDS and v == _LATER_FIELDS[k])}


def make_trial(study: str, index: int, point: dict, case: FlightCase, vehicle_fp: str, record: str = "summary",
               trace_every_s: float = 0.0) -> Trial:  # fmt: skip
    """A :class:`Trial` with its id: the hash of (study, point, case, record, trace interval, vehicle, flight revision)."""
    if record not in RECORDS:
        raise ValueError(f"record: must be one of {RECORDS}, got {record!r}")
    key = json.dumps({"study": study, "point": point, "case": _case_key(case), "record": record,
                      "trace_every_s": trace_every_s, "vehicle": vehicle_fp, "flight_revision": FLIGHT_REVISION},
                     sort_keys=True)  # fmt: skip
    trial_id = hashlib.sha256(key.encode()).hexdigest()[:20]
    return Trial(trial_id, study, index, tuple(point.items()), case, record, float(trace_every_s))


def _summary(r: FlightResult) -> dict:
    f = r.final_state
    e = r.estimator_error_rms
    return {
        "recovered": r.recovered,
        "touched_ground": r.touched_ground,
        "settle_time_s": r.settle_time_s,
        "worst_altitude_loss_m": r.worst_altitude_loss_m,
        "horizontal_drift_m": r.horizontal_drift_m,
        "max_horizontal_drift_m": r.max_horizontal_drift_m,
        "final_x_m": f["position_m"][0],
        "final_y_m": f["position_m"][1],
        "final_z_m": f["position_m"][2],
        "final_roll_deg": f["euler_deg"][0],
        "final_pitch_deg": f["euler_deg"][1],
        "final_yaw_deg": f["euler_deg"][2],
        "est_err_xy_m": e["horizontal_position_m"],
        "est_err_z_m": e["altitude_m"],
        "est_err_attitude_deg": e["attitude_deg"],
        "fallbacks": r.fallbacks,
        "saturated_fraction": r.saturated_fraction,
        "controller_us_median": r.controller_time_us["median"],
        "controller_us_p99": r.controller_time_us["p99"],
        "estimator_us_median": r.estimator_time_us["median"],
        "estimator_us_p99": r.estimator_time_us["p99"],
        "wall_s": r.wall_s,
        "real_time_factor": r.real_time_factor,
    }


def _drift_trace(trace: FlightTrace, every_s: float) -> dict:
    """Horizontal drift from the start point (true) and the estimator's horizontal error, every ``every_s``."""
    t = trace.time_s - trace.time_s[0] + (trace.time_s[1] - trace.time_s[0])  # time since the start, s
    step = max(1, int(round(every_s / (t[1] - t[0])))) if len(t) > 1 else 1
    idx = np.arange(step - 1, len(t), step)
    x = trace.true_x
    drift = np.hypot(x[idx, 0] - x[0, 0], x[idx, 1] - x[0, 1])
    err = np.hypot(trace.est_x[idx, 0] - x[idx, 0], trace.est_x[idx, 1] - x[idx, 1])
    return {"time_s": t[idx].tolist(), "drift_m": drift.tolist(), "est_err_xy_m": err.tolist()}


def _timing(trace: FlightTrace, control_rate_hz: float) -> dict:
    """Per-sample onboard cost (estimator + controller) against the sample period."""
    total = trace.controller_s + trace.estimator_s
    period = 1.0 / control_rate_hz
    return {
        "samples": int(len(total)),
        "sample_us_median": float(np.median(total) * 1e6),
        "sample_us_p99": float(np.percentile(total, 99) * 1e6),
        "sample_us_max": float(total.max() * 1e6),
        "controller_us_max": float(trace.controller_s.max() * 1e6),
        "deadline_miss_fraction": float(np.mean(total > period)),
        "load_average_1min": os.getloadavg()[0],  # timing is what the machine did under this load
    }


def run_trial(vehicle: Vehicle, trial: Trial) -> dict:
    """Fly ``trial`` on ``vehicle``; its result as a flat dict, JSON-able (non-finite numbers are None).

    A flight that raises (a bug, or a numerical blow-up) is recorded as
    ``{"recovered": False, "error": "..."}`` rather than ending the sweep;
    the report lists such trials.  An exception caused by Ctrl-C is raised
    as KeyboardInterrupt, never recorded.
    """
    return clean(_run_trial(vehicle, trial))


def _run_trial(vehicle: Vehicle, trial: Trial) -> dict:
    try:
        if trial.record == "summary":
            return _summary(fly(trial.case, vehicle))
        result, trace = fly_traced(trial.case, vehicle)
    except Exception as err:  # noqa: BLE001 - one bad flight must not lose the sweep; reported
        raise_if_interrupt(err)  # Ctrl-C inside a numba kernel comes back as a SystemError: not a result
        return {"recovered": False, "error": f"{type(err).__name__}: {err}"}
    out = _summary(result)
    if trial.record == "drift":
        out["trace"] = _drift_trace(trace, trial.trace_every_s)
    else:
        out.update(_timing(trace, trial.case.control_rate_hz))
    return out


def run_chunk(vehicle: Vehicle, trials: list[Trial]) -> list[tuple[str, dict]]:
    """Run ``trials`` one after the other: ``[(trial_id, result), ...]`` (the unit of work of a worker).

    Raises KeyboardInterrupt when a signal came during a trial (:func:`autopilot.study.interrupts.trial`):
    that trial's result is never returned.
    """
    rows = []
    for t in trials:
        with interrupts.trial():
            result = run_trial(vehicle, t)
        rows.append((t.trial_id, result))
    return rows


def deterministic(result: dict) -> dict:
    """``result`` without its wall-time fields: what must be identical wherever the trial ran."""
    return {k: v for k, v in result.items() if k not in TIMING_FIELDS}


def clean(value):
    """``value`` with every non-finite float replaced by None (strict JSON; the same in memory and on disk)."""
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
