"""What the parameters configure onboard, and what a change of one does in flight.

The functions build the pieces the parameters decide (the estimator and
controllers, the mode configuration, the feedback ratios of the motion
limits); :class:`ParamChanges` refuses the changes that cannot be made now
and applies the others to the parts it is handed (switch or retune the
controller, rebuild the filter, reconfigure the modes and failsafes, and the
motion limits it holds), then saves the file.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from autopilot import parameters as P
from autopilot.control.limits import FeedbackRatios
from autopilot.estimation.options import from_bits
from autopilot.flight import sticks as stick_map
from autopilot.flight.failsafes import FailsafeMonitor
from autopilot.flight.modes import ModeConfig, ModeMachine
from autopilot.mavlink.params import ParamStore
from autopilot.onboard import Onboard
from autopilot.param_file import Announce, StoredParameters
from sim.params import Vehicle

if TYPE_CHECKING:
    from autopilot.autopilot import AutopilotOptions


def mode_config(params: ParamStore, vehicle: Vehicle, options: AutopilotOptions) -> ModeConfig:
    """The parameters' mode configuration; ALTCTL kept inside the ultrasonic's beam when it is the only height
    sensor (the paper's electronics: beyond the beam the height goes unmeasured and the failsafe lands)."""
    if options.barometer or options.position_sensor:
        return P.mode_config(params)
    beam = vehicle.sensors.ultrasonic.beam_half_angle_rad
    return P.mode_config(params, altitude_tilt_max_rad=stick_map.range_tilt_max_rad(beam))


def build_onboard(params: ParamStore, vehicle: Vehicle, options: AutopilotOptions, initial_state) -> Onboard:
    """The estimator and controllers the parameters choose, at QP_CTRL_RATE, the estimate starting at ``initial_state``."""
    return Onboard(vehicle, "sdre" if params.get("QP_CTRL") == 1 else "lqg",
                   P.estimator_options(params),
                   float(params.get("QP_CTRL_RATE")), initial_state=initial_state,
                   weights=P.lqr_weights(params),
                   position_sensor=options.position_sensor, barometer=options.barometer,
                   estimator_noise=P.estimator_noise(params, vehicle),
                   gate_probability=float(params.get("KF_GATE")))  # fmt: skip


def feedback_ratios(onboard: Onboard) -> FeedbackRatios:
    """The cascade inside the hover LQR gain (the SDRE's near hover), for the motion limits."""
    return FeedbackRatios.from_gain(onboard.controller_of("lqr").gain("position"))


class ParamChanges:
    """The validator and listener of one autopilot's parameter set, and the motion limits the parameters set.

    Parameters
    ----------
    stored : StoredParameters
        The parameter set and its file (saved after every change).
    vehicle : Vehicle
    options : AutopilotOptions
    onboard : callable
        The estimator and controllers now (:class:`Onboard`; rebuilt on a rate change).
    rebuild_onboard : callable
        Rebuilds them at the new QP_CTRL_RATE, the estimate starting at the state handed in.
    modes : ModeMachine
        Reconfigured on every change (and whether it is armed refuses some).
    failsafes : FailsafeMonitor
        Reconfigured on every change.
    announce : callable
        A STATUSTEXT to the ground stations (``text``).

    Attributes
    ----------
    motion_limits : MotionLimits
        PX4's tilt and speed limits (MPC_*), as the parameters set them now.
    feedback_ratios : FeedbackRatios
        The cascade inside the hover LQR gain, for the motion limits (rebuilt when an LQR weight changes).
    """

    def __init__(self, stored: StoredParameters, vehicle: Vehicle, options: AutopilotOptions, *,
                 onboard: Callable[[], Onboard], rebuild_onboard: Callable[[np.ndarray], None], modes: ModeMachine,
                 failsafes: FailsafeMonitor, announce: Announce) -> None:  # fmt: skip
        self._stored = stored
        self._params = stored.store
        self._vehicle = vehicle
        self._options = options
        self._onboard = onboard
        self._rebuild_onboard = rebuild_onboard
        self._modes = modes
        self._failsafes = failsafes
        self._announce = announce
        self.motion_limits = P.motion_limits(self._params)
        self.feedback_ratios = feedback_ratios(onboard())

    def validate(self, name: str, value) -> str | None:
        """Why ``name = value`` cannot be set now (None: it can)."""
        armed, barometer = self._modes.armed, self._options.barometer
        if name.startswith("KF_") and armed:
            return f"{name} can only change while disarmed (the filter is rebuilt)"
        if name == "KF_SWITCHES" and barometer and P.validate(name, value) is None:
            if not from_bits(value).time_varying:
                return "KF_SWITCHES: fixed gains (time_varying off) cannot fuse the barometer this vehicle has"
        if name == "QP_CTRL_RATE" and armed:
            return "QP_CTRL_RATE can only change while disarmed"
        return None

    def changed(self, name: str, value) -> None:
        """Apply a change of ``name`` (to ``value``) and save the parameter file."""
        params, onboard = self._params, self._onboard()
        if name == "QP_CTRL":
            label = "SDRE" if value == 1 else "LQG"
            onboard.switch_controller("sdre" if value == 1 else "lqr")
            self._announce(f"Controller switched to {label}")
        elif name.startswith("LQR_"):
            onboard.retune_controllers(P.lqr_weights(params))
        elif name == "QP_CTRL_RATE":
            self._rebuild_onboard(np.array(onboard.estimator.estimate.x))
        elif name in ("SDRE_FACTOR", "SDRE_TILT_Q"):
            onboard.configure_sdre("wrench" if params.get("SDRE_FACTOR") == 1 else "vertical_thrust",
                                   bool(params.get("SDRE_TILT_Q")))  # fmt: skip
        elif name.startswith("KF_"):
            onboard.retune_estimator(P.estimator_noise(params, self._vehicle), float(params.get("KF_GATE")),
                                     P.estimator_options(params))  # fmt: skip
            if name == "KF_SWITCHES":
                self._announce(f"Estimator switches: {onboard.estimator_name}")
        # the mode machine's and the failsafes' configuration: cheap to rebuild, so always (nothing to forget)
        self._modes.config = mode_config(params, self._vehicle, self._options)
        self._failsafes.config = P.failsafe_config(params)
        self.motion_limits = P.motion_limits(params)
        if name.startswith("LQR_"):
            self.feedback_ratios = feedback_ratios(self._onboard())
        self._stored.note_change(name)
        self._stored.save(self._announce)
