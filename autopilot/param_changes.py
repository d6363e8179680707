"""What the parameters configure onboard, and what a change of one does in flight.

The functions build the pieces the parameters decide (the estimator and
controllers, the mode configuration, the feedback ratios of the motion
limits); :class:`ParamChanges` refuses the changes that cannot be made now
and applies the others to the :class:`~autopilot.autopilot.Autopilot` it
belongs to (switch or retune the controller, rebuild the filter, reconfigure
the modes and failsafes), then saves the file.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from autopilot import parameters as P
from autopilot.control.limits import FeedbackRatios
from autopilot.estimation.options import from_bits
from autopilot.flight import sticks as stick_map
from autopilot.flight.modes import ModeConfig
from autopilot.mavlink.params import ParamStore
from autopilot.onboard import Onboard
from sim.params import Vehicle

if TYPE_CHECKING:
    from autopilot.autopilot import Autopilot, AutopilotOptions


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
    return FeedbackRatios.from_gain(onboard._controller("lqr").gain("position"))


class ParamChanges:
    """The validator and listener of one autopilot's parameter set.

    Parameters
    ----------
    ap : Autopilot
        The autopilot reconfigured on a change (its onboard software,
        modes, failsafes and motion limits).
    """

    def __init__(self, ap: Autopilot) -> None:
        self._ap = ap

    def validate(self, name: str, value) -> str | None:
        """Why ``name = value`` cannot be set now (None: it can)."""
        armed, barometer = self._ap.modes.armed, self._ap.options.barometer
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
        ap = self._ap
        params, onboard = ap.params, ap.onboard
        if name == "QP_CTRL":
            label = "SDRE" if value == 1 else "LQG"
            onboard.switch_controller("sdre" if value == 1 else "lqr")
            ap.protocol.announce(f"Controller switched to {label}")
        elif name.startswith("LQR_"):
            weights = P.lqr_weights(params)
            for ctrl in onboard._controllers.values():
                ctrl.set_weights(weights)
        elif name == "QP_CTRL_RATE":
            ap.rebuild_onboard(np.array(onboard.estimator.estimate.x))
        elif name in ("SDRE_FACTOR", "SDRE_TILT_Q"):
            onboard.configure_sdre("wrench" if params.get("SDRE_FACTOR") == 1 else "vertical_thrust",
                                   bool(params.get("SDRE_TILT_Q")))  # fmt: skip
        elif name.startswith("KF_"):
            onboard.retune_estimator(P.estimator_noise(params, ap.vehicle), float(params.get("KF_GATE")),
                                     P.estimator_options(params))  # fmt: skip
            if name == "KF_SWITCHES":
                ap.protocol.announce(f"Estimator switches: {onboard.estimator_name}")
        # the mode machine's and the failsafes' configuration: cheap to rebuild, so always (nothing to forget)
        ap.modes.config = mode_config(params, ap.vehicle, ap.options)
        ap.failsafes.config = P.failsafe_config(params)
        ap.motion_limits = P.motion_limits(params)
        if name.startswith("LQR_"):
            ap.feedback_ratios = feedback_ratios(ap.onboard)
        ap.stored_params.note_change(name)
        ap.stored_params.save(ap.protocol.announce)
