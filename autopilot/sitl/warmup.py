"""Compile the flight code before a flight needs it (numba's just-in-time kernels).

Every kernel is ``numba.njit(cache=True)``: compiled on its first call, then
loaded from the on-disk cache by later processes.  A cold compile takes tens
of seconds; inside a flight that stalls the loop (the link drops, an in-flight
switch to SDRE froze it for 3 s).  :func:`warm_up` calls every kernel a
flight can reach, in every variant (LQR and SDRE, the Kalman filter's kinds,
with and without the position sensor, altitude, position and attitude
modes, the plant and sensors, the mixer; the controllers' compiled samples
and the reference path they hand unusual samples to), before the link comes up.  With a
warm cache it only loads what is cached.

:class:`CompileWatch` sees every compilation (numba's ``numba:compile``
event, fired only on a cache miss) and counts every signature any loaded
dispatcher holds (a compile or a cache load), so a test can check that
nothing is built after the warm-up.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from numba.core import event
from numba.core.registry import CPUDispatcher

__all__ = ["CompileWatch", "compile_notice", "dispatcher_signatures", "warm_up"]

#: What :func:`warm_up` says when it has to compile (the cache is cold), and when it is done.
COMPILING_TEXT = "compiling flight code (first start only) ..."
DONE_TEXT = "... done in {:.0f} s"


class CompileWatch(event.Listener):
    """Counts numba compilations (cache misses) while installed; calls ``on_first`` at the first.

    Use as a context manager: ``with CompileWatch() as w: ...; w.compiled``.
    """

    def __init__(self, on_first: Callable[[], None] | None = None) -> None:
        self.compiled: list[str] = []  # the compiled functions' qualified names, in order
        self._on_first = on_first

    def on_start(self, ev: event.Event) -> None:
        if not self.compiled and self._on_first is not None:
            self._on_first()
        self.compiled.append(ev.data["dispatcher"].py_func.__qualname__)

    def on_end(self, ev: event.Event) -> None:
        pass

    def __enter__(self) -> CompileWatch:
        event.register("numba:compile", self)
        return self

    def __exit__(self, *exc) -> None:
        event.unregister("numba:compile", self)


def dispatcher_signatures() -> dict[str, int]:
    """Every numba dispatcher of the project's loaded modules and how many signatures it holds."""
    out = {}
    for name, module in list(sys.modules.items()):
        if module is None or not name.startswith(("sim.", "autopilot.")):
            continue
        for attr, obj in list(vars(module).items()):
            if isinstance(obj, CPUDispatcher):
                out[f"{name}.{attr}"] = len(obj.signatures)
    return out


@contextmanager
def compile_notice(say: Callable[[str], None] | None) -> Iterator[CompileWatch]:
    """Within the block, tell ``say`` `COMPILING_TEXT` at the first compilation and `DONE_TEXT` at the end.

    Nothing is said when nothing compiles (a warm cache), nor the end when the block raises.
    """
    t0 = time.monotonic()
    with CompileWatch(on_first=(lambda: say(COMPILING_TEXT)) if say else None) as watch:
        yield watch
    if watch.compiled and say:
        say(DONE_TEXT.format(time.monotonic() - t0))


def _fuse_every_group(vehicle) -> None:
    """A Kalman estimator fuses one reading of every group (the kernels each group calls; the steady filter
    calls the same signatures, and its ``dlqe`` design would cost start-up a tenth of a second)."""
    import numpy as np

    from autopilot.estimation.kalman import KalmanEstimator
    from sim.readings import BarometerReading, ImuReading, PositionReading, SensorReadings, UltrasonicReading

    z3 = np.zeros(3)
    readings = SensorReadings(ImuReading(0.0, z3, z3, z3, np.array([1.0, 0.0, 0.0, 0.0]), z3),
                              UltrasonicReading(0.0, 1.0, "ok"), PositionReading(0.0, z3, z3),
                              BarometerReading(0.0, 1.0))  # fmt: skip
    est = KalmanEstimator(vehicle, kind="time_varying", position_sensor=True, barometer=True,
                          initial_state=np.r_[0.0, 0.0, 1.0, np.zeros(9)])  # fmt: skip
    est.predict(est.model.hover_wrench, 0.002)
    est.update(readings)


def warm_up(vehicle=None, say: Callable[[str], None] | None = None) -> float:
    """Compile (or load from the cache) every kernel a flight can reach; the wall seconds it took.

    Parameters
    ----------
    vehicle : sim.params.Vehicle, optional
        The vehicle to fly (default: the shipped default); the kernels' types do not depend on it.
    say : callable, optional
        Told when something has to be compiled (a cold cache), see `compile_notice`.
    """
    from autopilot.control.sample import reference_samples
    from autopilot.sitl.headless import FlightCase, fly
    from autopilot.autopilot import AutopilotOptions
    from autopilot.sitl.simulated_vehicle import SimulatedVehicle
    from sim.params import load_vehicle

    t0 = time.monotonic()
    v = load_vehicle("default") if vehicle is None else vehicle
    with compile_notice(say):
        # in the air, tilted (the estimator's and controllers' flight paths), every variant
        for controller in ("lqg", "sdre"):
            for estimator in ("kalman", "ekf"):
                for position_sensor in (False, True):
                    fly(FlightCase(controller=controller, estimator=estimator, duration_s=0.02, roll0_deg=5.0,
                                   position_sensor=position_sensor), v)  # fmt: skip
        fly(FlightCase(controller="lqr", estimator="truth", duration_s=0.02, kalman_kind="steady"), v)
        # a reading of every group (each one compiled call: imu_step, ultrasonic_step, position_step,
        # barometer_step), the sonar's and the barometer's not reached by the short flights above
        _fuse_every_group(v)
        # the controllers' reference path, which a compiled sample hands the unusual samples to (a non-finite
        # estimate, gimbal lock, a CARE fallback): its kernels are called from Python there
        with reference_samples():
            for controller in ("lqg", "sdre"):
                for position_sensor in (False, True):
                    fly(FlightCase(controller=controller, duration_s=0.02, roll0_deg=5.0,
                                   position_sensor=position_sensor), v)  # fmt: skip
        fly(FlightCase(controller="lqg", duration_s=0.02, kalman_kind="steady", position_sensor=True), v)
        # the MAVLink vehicle on the ground (its construction runs both controllers in every mode)
        for position_sensor in (False, True):
            ap = SimulatedVehicle(v, AutopilotOptions(position_sensor=position_sensor))
            for _ in range(10):
                ap.step()
    return time.monotonic() - t0
