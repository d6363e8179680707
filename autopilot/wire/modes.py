"""PX4's flight-mode numbers: the one table both ends read.

MAVLink leaves HEARTBEAT's ``custom_mode`` to the autopilot; PX4 puts the
main mode in bits 16-23 and the sub mode in bits 24-31 (``px4_custom_mode.h``).
The autopilot reports its modes in this layout and the ground station names
them from it, so QGroundControl, MAVProxy, MAVSDK and our ground station all
name the modes alike.
"""

from __future__ import annotations

__all__ = ["PX4_AUTO", "PX4_MODES", "PX4_POSCTL_ORBIT", "px4_custom_mode", "px4_main_sub"]

#: PX4 mode name -> (main mode, sub mode), named as PX4 and QGroundControl name them.
PX4_MODES: dict[str, tuple[int, int]] = {
    "MANUAL": (1, 0),
    "ALTCTL": (2, 0),
    "POSCTL": (3, 0),
    "AUTO.READY": (4, 1),
    "AUTO.TAKEOFF": (4, 2),
    "AUTO.LOITER": (4, 3),
    "AUTO.MISSION": (4, 4),
    "AUTO.RTL": (4, 5),
    "AUTO.LAND": (4, 6),
    "AUTO.FOLLOW_TARGET": (4, 8),
    "AUTO.PRECLAND": (4, 9),
    "ACRO": (5, 0),
    "OFFBOARD": (6, 0),
    "STABILIZED": (7, 0),
}
#: POSCTL's ORBIT sub mode (PX4_CUSTOM_SUB_MODE_POSCTL_ORBIT): entered by MAV_CMD_DO_ORBIT, not by name, and
#: named by its main mode (POSCTL) on the ground, as PX4 ignores sub modes outside AUTO.
PX4_POSCTL_ORBIT: tuple[int, int] = (3, 1)
#: The main mode whose sub modes are modes of their own (AUTO).
PX4_AUTO = 4


def px4_custom_mode(main: int, sub: int) -> int:
    """The 32-bit ``custom_mode`` for PX4 main and sub mode numbers."""
    return (int(main) << 16) | (int(sub) << 24)


def px4_main_sub(custom_mode: int) -> tuple[int, int]:
    """The (main, sub) mode numbers in a ``custom_mode`` (the low 16 bits ignored)."""
    return (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF
