"""Compile the flight code before a flight needs it (numba's just-in-time kernels).

Every kernel is cached on disk (:func:`sim.kernel_cache.njit`): compiled on its first call, then
loaded from the cache by later processes.  A cold compile takes tens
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

import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, nullcontext

from numba.core import event
from numba.core.registry import CPUDispatcher

__all__ = ["CompileWatch", "cache_is_cold", "compile_cold_cache_side_by_side", "compile_notice", "compile_side_by_side",
           "dispatcher_signatures", "warm_up", "warm_up_part"]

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
        self.note(ev.data["dispatcher"].py_func.__qualname__)

    def note(self, name: str) -> None:
        """Count a compilation by ``name`` (numba's events call this; so does a compile in other processes)."""
        if not self.compiled and self._on_first is not None:
            self._on_first()
        self.compiled.append(name)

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


def _estimators_and_world(vehicle) -> None:
    """The Kalman filter's kernels (each kind fuses a few readings of every group), then the plant's and
    sensors' (flights on the true state: their LQR kernels are the other part's first, loaded by then)."""
    import numpy as np

    from autopilot.estimation.kalman import KalmanEstimator
    from autopilot.onboard import estimator_options
    from autopilot.sitl.headless import FlightCase, fly
    from sim.world import World

    for spec in ("kalman", "ekf", "paper"):
        for position_sensor in (False, True):
            est = KalmanEstimator(vehicle, options=estimator_options(spec), position_sensor=position_sensor,
                                  initial_state=np.r_[0.0, 0.0, 1.0, np.zeros(9)])  # fmt: skip
            for k in range(3):
                est.predict(est.model.hover_wrench, 0.002)
                est.update(_every_group_reading(0.01 * k, accel_z_m_s2=9.81, position=position_sensor))
    for position_sensor in (False, True):
        fly(FlightCase(controller="lqr", estimator="truth", duration_s=0.02, roll0_deg=5.0,
                       position_sensor=position_sensor), vehicle)  # fmt: skip
    world = World(vehicle, np.random.default_rng(0), position_sensor=True, barometer=True)
    for _ in range(20):  # the sensors read from a Truth (a vehicle held or tossed), and its Euler angles
        truth = world.plant.step(np.full(4, 400.0))
        world.sensors.sample(truth)
        truth.euler_rad


def _controllers(vehicle) -> None:
    """The controllers' kernels, without a world: both controllers in every mode, on the compiled path (with the
    compiled LQG sample, estimator and LQR in one kernel) and on the reference path; then the barometer's and
    the steady filter's updates (balancing the halves)."""
    import numpy as np

    from autopilot.control.interface import Setpoint
    from autopilot.control.sample import reference_samples
    from autopilot.estimation.kalman import KalmanEstimator
    from autopilot.onboard import Onboard

    x = np.zeros(12)
    x[2], x[6] = 1.0, 0.05  # 1 m up, rolled a little (tilted, as in flight)
    x.setflags(write=False)  # as an estimator hands it
    for reference in (False, True):
        with reference_samples() if reference else nullcontext():
            for position_sensor in (False, True):
                onboard = Onboard(vehicle, controller="lqg", estimator="kalman", position_sensor=position_sensor)
                onboard.warm_up()
                sdre = onboard.controller_of("sdre")  # a second sample of a mode: the warm-started one
                for mode in ("altitude", "position", "attitude"):
                    for _ in range(2):
                        sdre.compute(0.0, x, Setpoint(mode=mode, position_m=(0.0, 0.0, 1.0)), onboard.dt_s)
    # the barometer's update and the steady filter's (the other part's kernels they share are loaded by now)
    _fuse_every_group(vehicle)
    steady = KalmanEstimator(vehicle, kind="steady", position_sensor=True,
                             initial_state=np.r_[0.0, 0.0, 1.0, np.zeros(9)])  # fmt: skip
    steady.predict(steady.model.hover_wrench, 0.002)
    steady.update(_every_group_reading(0.0, accel_z_m_s2=9.81))


#: The warm-up's two halves, each about half its compile time and neither calling a kernel of the other's (but
#: for a few small ones, loaded by then): `compile_side_by_side` compiles them in two processes at once (a cold
#: cache on a machine with a core to spare, e.g. the test suite's start); together they reach every kernel and
#: signature `warm_up` does.
PARTS = {"estimators_and_world": _estimators_and_world, "controllers": _controllers}


def warm_up_part(part: str, vehicle=None) -> None:
    """Compile (or load) one of `PARTS`'s kernels."""
    from sim.params import load_vehicle

    if part not in PARTS:
        raise ValueError(f"part: must be one of {tuple(PARTS)}, got {part!r}")
    PARTS[part](load_vehicle("default") if vehicle is None else vehicle)


def compile_side_by_side(timeout_s: float = 900.0) -> float:
    """Run every one of `PARTS` in a process of its own, at once; the wall seconds it took.

    Numba compiles in the process that calls a kernel, one function at a
    time: on a cold cache, two processes each compiling half and saving it to
    the on-disk cache halve the wait of one `warm_up`.  Raises
    ``RuntimeError`` with a part's stderr if it failed.
    """
    t0 = time.monotonic()
    procs = {part: subprocess.Popen([sys.executable, "-c", f"from autopilot.sitl.warmup import warm_up_part; "
                                     f"warm_up_part({part!r})"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
             for part in PARTS}  # fmt: skip
    try:
        for part, proc in procs.items():
            _, err = proc.communicate(timeout=timeout_s)
            if proc.returncode != 0:
                raise RuntimeError(f"warm-up part {part!r} failed (status {proc.returncode}): {err.decode()[-2000:]}")
    finally:  # interrupted (Ctrl-C, a timeout, a failed part): no compiling process outlives the call
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return time.monotonic() - t0


def compile_cold_cache_side_by_side(watch: CompileWatch) -> None:
    """On a cold cache and a machine with a core to spare, `compile_side_by_side` now (told to ``watch``).

    `warm_up` afterwards then only loads.  A part that fails leaves the rest
    to `warm_up`, which compiles in this process as it would have anyway.
    """
    if len(os.sched_getaffinity(0)) < 2 or not cache_is_cold():
        return
    watch.note("compile_side_by_side")
    try:
        compile_side_by_side()
    except (OSError, RuntimeError, subprocess.TimeoutExpired):
        pass


def cache_is_cold() -> bool:
    """Whether any of the flight's main kernels has nothing in numba's on-disk cache for this source."""
    from autopilot import onboard_sample
    from autopilot.control import riccati, sample
    from autopilot.estimation import compiled
    from sim import plant, sensors

    kernels = (plant.plant_run, sensors._imu_kernel, compiled.imu_step, compiled.predict_step,
               compiled.ultrasonic_step, sample.lqr_sample_kernel, sample.sdre_sample_kernel, riccati._newton_kernel,
               onboard_sample.onboard_sample_kernel, onboard_sample.onboard_imu_sample_kernel)
    try:
        return any(not k._cache._cache_file._load_index() for k in kernels)  # numba's index, checked by source stamp
    except Exception:  # noqa: BLE001 - numba's internals moved: say cold, which only costs a parallel warm-up
        return True


def _every_group_reading(t: float, accel_z_m_s2: float = 0.0, position: bool = True):
    """A `SensorReadings` with a reading of every group at ``t`` (level, at rest, 1 m up)."""
    import numpy as np

    from sim.readings import BarometerReading, ImuReading, PositionReading, SensorReadings, UltrasonicReading

    z3 = np.zeros(3)
    accel = np.array([0.0, 0.0, accel_z_m_s2])
    return SensorReadings(ImuReading(t, accel, z3, z3, np.array([1.0, 0.0, 0.0, 0.0]), z3),
                          UltrasonicReading(t, 1.0, "ok"), PositionReading(t, z3, z3) if position else None,
                          BarometerReading(t, 1.0))  # fmt: skip


def _fuse_every_group(vehicle) -> None:
    """A Kalman estimator fuses one reading of every group (the kernels each group calls; the steady filter
    calls the same signatures, and its ``dlqe`` design would cost start-up a tenth of a second)."""
    import numpy as np

    from autopilot.estimation.kalman import KalmanEstimator

    est = KalmanEstimator(vehicle, kind="time_varying", position_sensor=True, barometer=True,
                          initial_state=np.r_[0.0, 0.0, 1.0, np.zeros(9)])  # fmt: skip
    est.predict(est.model.hover_wrench, 0.002)
    est.update(_every_group_reading(0.0))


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
