"""The onboard control sample: estimator, then controller (LQR/LQG or SDRE), then mixer.

:class:`Onboard` is what runs on the paper's DSP every sampling interval; the
headless flight (``quad-sim fly``) and the autopilot process both drive it.
It owns the estimator and the controllers, switches between the controllers
without a jump in the rotor commands (the new one takes over the integrator
state), and keeps the per-sample cost the paper worries about.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from autopilot.control.interface import ControlOutput, Setpoint, control_output
from autopilot.control.linearize import hover_wrench
from autopilot.control.lqr import LqrController, LqrWeights
from autopilot.control.mixer import Mixer
from autopilot.control.sdre import FACTORIZATIONS, SdreController, tilt_scheduled_q
from autopilot.control.se3 import Se3Controller
from autopilot.estimation.kalman import KINDS, KalmanEstimator, TruthEstimator
from autopilot.estimation.options import EstimatorOptions, parse_estimator
from autopilot.onboard_sample import FusedSample, builds_fused, fusable
from sim.euler_model import EulerModelParams
from sim.params import Vehicle

CONTROLLERS = ("lqr", "lqg", "sdre", "se3")
ESTIMATORS = ("truth", "kalman", "ekf")  # and any spec of autopilot.estimation.options (paper, default-gate, ...)


def estimator_options(estimator: str | EstimatorOptions | None, controller: str = "lqg") -> EstimatorOptions | None:
    """The Kalman filter's switches of an ``estimator`` argument; None for ``truth``.

    ``estimator`` is ``"truth"``, a spec (``"kalman"``, ``"paper"``,
    ``"default-gate"``: :func:`~autopilot.estimation.options.parse_estimator`),
    an :class:`EstimatorOptions`, or None (``kalman`` for ``lqg``, ``truth``
    otherwise).  Raises ValueError naming ``estimator``.
    """
    if estimator is None:
        estimator = "kalman" if controller == "lqg" else "truth"
    if isinstance(estimator, EstimatorOptions):
        return estimator
    if not isinstance(estimator, str):
        raise ValueError(f"estimator: must be truth or an estimator spec, got {estimator!r}")
    if estimator.strip().lower() == "truth":
        return None
    return parse_estimator(estimator)


@dataclass(frozen=True)
class SampleStats:
    """Cost of one sample, s."""

    estimator_s: float
    controller_s: float


class Onboard:
    """Estimator + controllers + mixer, one control sample at a time.

    Parameters
    ----------
    vehicle : Vehicle
        The model the onboard software is designed on (it may differ from the plant's).
    controller : {"lqr", "lqg", "sdre", "se3"}
        ``lqg`` is LQR on the Kalman estimate; the estimator is chosen by ``estimator``.
        ``se3``: the geometric controller of Lee et al. (:mod:`autopilot.control.se3`).
    estimator : str, EstimatorOptions or None
        ``truth``, or the Kalman filter's switches as a spec (``kalman``
        = ``default``, ``paper``, ``ekf`` = ``default+thrust_projection``,
        ``paper+gate``, ...; :mod:`autopilot.estimation.options`).  None:
        ``kalman`` for ``lqg``, ``truth`` otherwise.
    rate_hz : float
        Control rate.
    initial_state : (12,) array, the estimator's starting point.
    kalman_kind : {"time_varying", "steady"} or None
        Overrides the options' ``time_varying`` switch (None: as they say).
    position_sensor, barometer : bool or None
        Fuse the position sensor / the barometer (None: as the vehicle file says).
    tilt_compensation : bool
        The LQR/LQG divides its collective by ``cos phi cos theta`` (capped), as the SDRE does.

    Attributes
    ----------
    last_output : ControlOutput or None
        The last sample's controller output (None while idle).
    last_stats : SampleStats
        The last sample's estimator and controller wall time (built when asked for, from
        ``last_estimator_s`` and ``last_controller_s``, which a per-sample reader takes directly).
    last_x_hat : ndarray (12,)
        The state estimate the last sample controlled on (read-only).
    """

    def __init__(self, vehicle: Vehicle, controller: str = "lqg", estimator: str | None = None,
                 rate_hz: float = 500.0, initial_state=None, kalman_kind: str | None = None,
                 weights: LqrWeights | None = None, position_sensor: bool | None = None,
                 estimator_noise=None, gate_probability: float = 0.999, barometer: bool | None = None,
                 tilt_compensation: bool = False):  # fmt: skip
        if controller not in CONTROLLERS:
            raise ValueError(f"controller: must be one of {CONTROLLERS}, got {controller!r}")
        options = estimator_options(estimator, controller)
        if options is not None and kalman_kind is not None:
            if kalman_kind not in KINDS:
                raise ValueError(f"kalman_kind: must be one of {KINDS} or None, got {kalman_kind!r}")
            options = replace(options, time_varying=kalman_kind == "time_varying")
        self.vehicle = vehicle
        self.rate_hz = float(rate_hz)
        self.dt_s = 1.0 / self.rate_hz
        #: ``"truth"`` or the spec of the Kalman filter's switches (``"default"``, ``"paper"``, ...)
        self.estimator_name = "truth" if options is None else options.spec()
        self.estimator_options = options
        self._kalman_options = dict(rate_hz=rate_hz, position_sensor=position_sensor, options=options,
                                    barometer=barometer)  # fmt: skip
        if options is not None:
            self.estimator = KalmanEstimator(vehicle, initial_state=initial_state, noise=estimator_noise,
                                             gate_probability=gate_probability, **self._kalman_options)  # fmt: skip
        else:
            self.estimator = TruthEstimator(initial_state)
        self.mixer = Mixer(vehicle)
        self._weights = weights
        self._sdre_options = {"factorization": "vertical_thrust", "tilt_scheduled_q": False}
        self._controllers: dict[str, object] = {}
        self._tilt_compensation = bool(tilt_compensation)
        self.controller_name = controller if controller in ("sdre", "se3") else "lqr"
        self.controller = self.controller_of(self.controller_name)
        self._hover = hover_wrench(EulerModelParams.from_vehicle(vehicle))
        self._wrench_applied = self._hover.copy()
        self._output: ControlOutput | None = None  # the last sample's (see last_output)
        self._output_fields = None  # or what a compiled sample left to build it from
        self.last_fallback: str | None = None  # the last sample's ControlOutput.fallback and .saturated, which
        self.last_saturated = False  # a per-sample reader takes directly (no ControlOutput built)
        self._fused = None  # the compiled sample (autopilot.onboard_sample) of the estimator and controller,
        self._fused_estimator = self._fused_controller = None  # which they are (None: not fusable)
        self._fuse = builds_fused()
        self.last_estimator_s = 0.0  # the last sample's estimator wall time, s
        self.last_controller_s = 0.0  # and its controller's (mixer included)
        self.last_x_hat = self.estimator.estimate.x  # the state estimate the last sample controlled on

    @property
    def label(self) -> str:
        """``lqg`` for LQR on the Kalman estimate, else the controller's name."""
        if self.controller_name == "lqr" and self.estimator_name != "truth":
            return "lqg"
        return self.controller_name

    def controller_of(self, name: str):
        """The controller ``name`` (``lqr``, ``sdre``, ``se3``), built on first use."""
        if name not in self._controllers:
            if name == "sdre":
                o = self._sdre_options
                weights = self._weights or LqrWeights()
                q_of_x = tilt_scheduled_q(weights) if o["tilt_scheduled_q"] else None
                self._controllers[name] = SdreController(self.vehicle, weights, self.rate_hz, self.mixer, q_of_x,
                                                         factorization=o["factorization"])  # fmt: skip
            elif name == "se3":
                self._controllers[name] = Se3Controller(self.vehicle, rate_hz=self.rate_hz, mixer=self.mixer,
                                                        weights=self._weights)  # fmt: skip
            else:
                self._controllers[name] = LqrController(self.vehicle, self._weights, self.rate_hz, self.mixer,
                                                        tilt_compensation=self._tilt_compensation)  # fmt: skip
        return self._controllers[name]

    def retune_controllers(self, weights) -> None:
        """New LQR weights for the controllers built so far."""
        for ctrl in self._controllers.values():
            ctrl.set_weights(weights)

    def configure_sdre(self, factorization: str = "vertical_thrust", tilt_scheduled_q: bool = False) -> None:
        """Rebuild the SDRE controller with another SDC factorisation or the tilt-scheduled Q(x) hook.

        In flight the new controller takes over the old one's integrator (bumpless).
        """
        if factorization not in FACTORIZATIONS:
            raise ValueError(f"factorization: must be one of {FACTORIZATIONS}, got {factorization!r}")
        self._sdre_options = {"factorization": factorization, "tilt_scheduled_q": bool(tilt_scheduled_q)}
        old = self._controllers.pop("sdre", None)
        new = self.controller_of("sdre")
        if old is not None:
            new.handover(old)
            if self.controller is old:
                self.controller = new

    def warm_up(self) -> None:
        """Build both controllers and run each once on a hover state, so that nothing compiles in flight.

        The compiled kernels (numba) are built on first use; a controller
        switch in flight must not stall the loop for the seconds a cold
        compile takes.  The controllers are reset afterwards.
        """
        x = np.zeros(12)
        x[2] = 1.0
        x.setflags(write=False)  # as an estimator hands it: a writable one would compile other specialisations
        for name in ("lqr", "sdre"):
            ctrl = self.controller_of(name)
            for mode in ("altitude", "position", "attitude"):
                ctrl.compute(0.0, x, Setpoint(mode=mode, position_m=(0.0, 0.0, 1.0)), self.dt_s)
            ctrl.reset()
        if self._fuse and fusable(self.estimator, self.controller_of("lqr")):
            FusedSample(self.estimator, self.controller_of("lqr")).warm_up(self.dt_s)

    def switch_controller(self, name: str) -> None:
        """Switch in flight to ``"lqr"``/``"lqg"``, ``"sdre"`` or ``"se3"`` without a jump (bumpless)."""
        name = "lqr" if name == "lqg" else name
        if name not in ("lqr", "sdre", "se3"):
            raise ValueError(f"name: must be one of {CONTROLLERS}, got {name!r}")
        if name == self.controller_name:
            return
        new = self.controller_of(name)
        new.handover(self.controller)
        self.controller, self.controller_name = new, name

    def retune_estimator(self, noise, gate_probability: float, options: EstimatorOptions | None = None) -> None:
        """A new Kalman filter with other noise figures (and ``options``: other switches), from the current estimate.

        ``options`` None keeps the filter's switches.
        """
        if self.estimator_name == "truth":
            return
        if options is not None:
            if not isinstance(options, EstimatorOptions):
                raise ValueError(f"options: must be an EstimatorOptions or None, got {options!r}")
            self.estimator_options = options
            self.estimator_name = options.spec()
            self._kalman_options["options"] = options
        x = np.array(self.estimator.estimate.x)
        self.estimator = KalmanEstimator(self.vehicle, initial_state=x, noise=noise, gate_probability=gate_probability,
                                         **self._kalman_options)  # fmt: skip

    @property
    def last_stats(self) -> SampleStats:
        """The last sample's estimator and controller wall time."""
        return SampleStats(self.last_estimator_s, self.last_controller_s)

    @property
    def last_estimate(self):
        """The estimate the last sample controlled on (``estimator.estimate``, built when asked for)."""
        return self.estimator.estimate

    def reset(self) -> None:
        """Forget integrators (on arming / before takeoff)."""
        self.controller.reset()

    def observe_truth(self, truth) -> None:
        """Hand the true state to a truth estimator (ignored by the Kalman filter)."""
        if self.estimator_name == "truth":
            self.estimator.observe_truth(truth)

    def step(self, time_s: float, readings, setpoint: Setpoint | None) -> np.ndarray:
        """One sample: predict, fuse ``readings``, control.  Returns the rotor commands (rad/s).

        ``setpoint`` None means idle on the ground: the rotors get 0 and the
        estimator is told the ground carries the weight.  The usual LQG
        sample runs as one compiled call (:mod:`autopilot.onboard_sample`),
        the rest on the reference path, with the same results.
        """
        if setpoint is not None:
            fused = self._fused
            if self._fused_estimator is not self.estimator or self._fused_controller is not self.controller:
                fused = self._fused_sample()
            if fused is not None:
                if self._wrench_applied is not None:  # the last sample ran on the reference path
                    fused.load_wrench(self._wrench_applied)
                    self._wrench_applied = None
                cmd = fused.step(self, time_s, readings, setpoint)
                if cmd is not None:
                    return cmd
        clock = time.perf_counter
        estimator = self.estimator
        t0 = clock()
        estimator.predict(self._applied_wrench(), self.dt_s)
        estimator.update(readings)
        fast = getattr(estimator, "current_x", None)  # x alone: no std, counters, NIS per sample
        x_hat = fast() if fast is not None else estimator.estimate.x
        t1 = clock()
        if setpoint is None:
            self.last_x_hat = x_hat
            self._wrench_applied = self._hover.copy()
            self._set_output(None)
            self.last_estimator_s, self.last_controller_s = t1 - t0, 0.0
            return np.zeros(4)
        return self.control_reference(time_s, x_hat, setpoint, t1 - t0)

    def control_reference(self, time_s: float, x_hat: np.ndarray, setpoint: Setpoint, estimator_s: float):
        """The controller's sample on ``x_hat`` (the estimator's work done, in ``estimator_s``): the rotor commands."""
        self.last_x_hat = x_hat
        t1 = time.perf_counter()
        out = self.controller.compute(time_s, x_hat, setpoint, self.dt_s)
        t2 = time.perf_counter()
        self._wrench_applied = out.wrench_applied
        self._set_output(out)
        self.last_estimator_s, self.last_controller_s = estimator_s, t2 - t1
        return out.rotor_speed_cmd_rad_s

    # ------------------------------------------------------------ the compiled sample's side
    def _fused_sample(self):
        """The compiled sample of the current estimator and controller (None when they have none)."""
        old = self._fused
        self._fused_estimator, self._fused_controller = self.estimator, self.controller
        if not (self._fuse and fusable(self.estimator, self.controller)):
            if old is not None and self._wrench_applied is None:
                self._wrench_applied = old.wrench()
            self._fused = None
            return None
        new = FusedSample(self.estimator, self.controller)
        new.load_wrench(self._applied_wrench())
        self._wrench_applied = None
        self._fused = new
        return new

    def _applied_wrench(self) -> np.ndarray:
        """The applied wrench the next prediction is driven by (the compiled sample keeps it after its samples)."""
        w = self._wrench_applied
        return self._fused.wrench() if w is None else w

    def fused_sample_done(self, outs: np.ndarray, row: int, x_hat: np.ndarray, speeds: np.ndarray, saturated: bool,
                          estimator_s: float, controller_s: float, mode: str, integral: float) -> None:  # fmt: skip
        """Record a compiled sample: ``outs[row]`` = demand, rotor speeds (``speeds``, a view), applied wrench,
        estimate (``x_hat``, a read-only view) (:mod:`.onboard_sample`).  The :class:`ControlOutput` is built
        when :attr:`last_output` is read.
        """
        self.last_x_hat = x_hat
        self._output = None
        self._output_fields = (outs, row, speeds, saturated, controller_s, mode, integral)
        self.last_fallback, self.last_saturated = None, saturated
        self.last_estimator_s, self.last_controller_s = estimator_s, controller_s

    def _set_output(self, out: ControlOutput | None) -> None:
        self._output, self._output_fields = out, None
        self.last_fallback = None if out is None else out.fallback
        self.last_saturated = False if out is None else out.saturated

    @property
    def last_thrust_n(self) -> float | None:
        """The last sample's applied collective thrust, N (None while idle), without building :attr:`last_output`."""
        fields = self._output_fields
        if fields is not None:
            return float(fields[0][fields[1], 8])
        out = self._output
        return None if out is None else float(out.wrench_applied[0])

    @property
    def last_compute_time_s(self) -> float | None:
        """The last sample's controller compute time, s (None while idle), without building :attr:`last_output`."""
        fields = self._output_fields
        if fields is not None:
            return fields[4]
        out = self._output
        return None if out is None else out.compute_time_s

    @property
    def last_output(self) -> ControlOutput | None:
        """The last sample's controller output (None while idle), built when first asked for."""
        if self._output_fields is not None:
            outs, row, speeds, saturated, controller_s, mode, integral = self._output_fields
            out = outs[row]
            self._output = control_output(speeds, out[0:4], out[8:12], saturated, controller_s, None,
                                          {"mode": mode, "altitude_integral_m_s": integral})  # fmt: skip
            self._output_fields = None
        return self._output
