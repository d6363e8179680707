"""What arrived at the vehicle's MAVLink core, by class, including what was refused."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class InputCounters:
    """What arrived, by class, including what was refused (telemetered and shown)."""

    messages: int = 0
    wrong_target: int = 0
    own_echo: int = 0
    rc_override: int = 0
    rc_refused_sysid: int = 0  # RC override / MANUAL_CONTROL refused: another target, or not MAV_GCS_SYSID (if set)
    manual_control: int = 0
    setpoints: int = 0
    setpoints_refused: int = 0
    gcs_heartbeats: int = 0
    bad_values: int = 0  # messages refused for NaN, infinite or out-of-range fields
    unhandled: int = 0
    handler_errors: int = 0
    texts_suppressed: int = 0  # refusal STATUSTEXTs not sent (rate limit)

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)
