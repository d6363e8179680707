"""The two failsafes on the pilot's streams: offboard setpoints lost, RC override silent.

The offboard stream lost for COM_OF_LOSS_T in OFFBOARD flies COM_OBL_RC_ACT
(hold by default; "return" needs a position sensor and flight, else it lands
or holds).  The RC override silent for COM_RC_LOSS_T releases the sticks
(centred sticks hold the altitude); MANUAL, which cannot fly without sticks,
falls back to ALTCTL.  They act through the mode machine's own commands and
set its ``offboard_lost`` and ``rc_lost`` flags, which
:class:`autopilot.flight.failsafes.FailsafeMonitor` reports with the others.
"""

from __future__ import annotations

from autopilot.flight.mode_types import OFFBOARD_LOSS_ACTIONS, Mode

__all__ = ["manual_without_sticks", "offboard_lost", "rc_timed_out"]


def manual_without_sticks(m) -> None:
    """MANUAL with no live sticks: hold the altitude in ALTCTL."""
    m._say("RC lost in manual: holding altitude", "WARNING")
    m._enter(Mode.ALTCTL)
    m.navigator.hold_here()


def rc_timed_out(m) -> None:
    """COM_RC_LOSS_T without RC override: the sticks are released (centred: altitude held)."""
    m.pilot.set_sticks(None, m._now)
    if not m.armed:
        return
    m.rc_lost = True
    if m.mode == Mode.MANUAL:
        manual_without_sticks(m)
    else:
        m._say(f"RC override lost for {m.config.rc_timeout_s:g} s: sticks released, altitude held", "WARNING")


def offboard_lost(m) -> None:
    """COM_OF_LOSS_T without a setpoint in OFFBOARD: COM_OBL_RC_ACT (hold by default)."""
    action = OFFBOARD_LOSS_ACTIONS.get(m.config.offboard_loss_action, "hold")
    m.offboard_lost = True
    if action == "return" and not (m.position_sensor and m.flying):
        action = "land" if m.flying else "hold"
    if action == "position" and not m.position_sensor:
        action = "altitude"
    verb = {"land": "landing", "return": "returning", "hold": "holding"}.get(action, f"{action} hold")
    m._say(f"Offboard setpoints lost: {verb}", "WARNING")
    if action == "land":
        m.land()
    elif action == "return":
        m.return_to_launch()
    elif action in ("position", "altitude"):
        m._enter(Mode.POSCTL if action == "position" else Mode.ALTCTL)
        m.navigator.hold_here()
    else:
        m._enter(Mode.LOITER)
        m.navigator.hold_here()
