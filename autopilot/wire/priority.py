"""How much each MAVLink message matters when a radio has no room for everything.

The emulated radio (``sim.radio``) drops and orders packets by an integer
priority; this module says which priority a datagram has, from the message
ids in its frame headers.
"""

from __future__ import annotations

from enum import IntEnum

from autopilot.wire._dialect import mavlink
from autopilot.wire.framing import frame_msgid, split_frames

__all__ = ["MESSAGE_PRIORITY", "Priority", "priority_of"]


class Priority(IntEnum):
    """How much a packet matters when the radio has no room for everything.

    Under congestion the radio evicts ``BULK`` before ``TELEMETRY`` before
    ``STATUS``, and never evicts a packet to make room for one of equal or
    lower priority.  It also transmits higher priorities first (FIFO within a
    level), so a command acknowledgement does not wait behind a queue of
    attitude samples.
    """

    #: High-rate raw data a ground station can live without (IMU, servo, RC echo, debug).
    BULK = 0
    #: The state telemetry a pilot watches (attitude, position, VFR_HUD, GPS).
    TELEMETRY = 1
    #: Low-rate health and liveness (HEARTBEAT, SYS_STATUS, STATUSTEXT, battery, home).
    STATUS = 2
    #: Protocol transactions and pilot input: commands, acks, params, missions, RC/manual/offboard setpoints.
    CONTROL = 3


def _ids(*names: str) -> set[int]:
    out = set()
    for name in names:
        value = getattr(mavlink, f"MAVLINK_MSG_ID_{name}", None)
        if value is not None:  # tolerate dialect differences
            out.add(value)
    return out


_CONTROL = _ids(
    "COMMAND_LONG", "COMMAND_INT", "COMMAND_ACK", "COMMAND_CANCEL",
    "PARAM_REQUEST_READ", "PARAM_REQUEST_LIST", "PARAM_SET", "PARAM_VALUE",
    "PARAM_EXT_REQUEST_READ", "PARAM_EXT_REQUEST_LIST", "PARAM_EXT_SET", "PARAM_EXT_VALUE", "PARAM_EXT_ACK",
    "MISSION_COUNT", "MISSION_ITEM", "MISSION_ITEM_INT", "MISSION_REQUEST", "MISSION_REQUEST_INT",
    "MISSION_REQUEST_LIST", "MISSION_REQUEST_PARTIAL_LIST", "MISSION_WRITE_PARTIAL_LIST", "MISSION_ACK",
    "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "MISSION_CURRENT", "MISSION_ITEM_REACHED",
    "SET_MODE", "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE",
    "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET",
    "SET_HOME_POSITION", "SET_GPS_GLOBAL_ORIGIN", "AUTOPILOT_VERSION", "PROTOCOL_VERSION",
    "REQUEST_DATA_STREAM", "SETUP_SIGNING", "CHANGE_OPERATOR_CONTROL", "CHANGE_OPERATOR_CONTROL_ACK",
    "FILE_TRANSFER_PROTOCOL", "LOG_REQUEST_LIST", "LOG_ENTRY", "LOG_REQUEST_DATA", "LOG_DATA",
    "LOG_ERASE", "LOG_REQUEST_END", "PING",
)  # fmt: skip
_STATUS = _ids(
    "HEARTBEAT", "SYS_STATUS", "STATUSTEXT", "EXTENDED_SYS_STATE", "RADIO_STATUS", "HOME_POSITION",
    "GPS_GLOBAL_ORIGIN", "BATTERY_STATUS", "SYSTEM_TIME", "TIMESYNC", "MESSAGE_INTERVAL",
    "ESTIMATOR_STATUS", "EVENT", "CURRENT_EVENT_SEQUENCE", "COMPONENT_INFORMATION", "COMPONENT_METADATA",
)  # fmt: skip
_TELEMETRY = _ids(
    "ATTITUDE", "ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "VFR_HUD",
    "GPS_RAW_INT", "GPS2_RAW", "ALTITUDE", "POSITION_TARGET_LOCAL_NED", "POSITION_TARGET_GLOBAL_INT",
    "ATTITUDE_TARGET", "NAV_CONTROLLER_OUTPUT", "ODOMETRY", "DISTANCE_SENSOR", "WIND_COV",
    "CONTROL_SYSTEM_STATE",
)  # fmt: skip

#: Message id -> `Priority`; ids not listed are `Priority.BULK`.
MESSAGE_PRIORITY: dict[int, Priority] = {}
for _group, _prio in ((_TELEMETRY, Priority.TELEMETRY), (_STATUS, Priority.STATUS), (_CONTROL, Priority.CONTROL)):
    for _msgid in _group:
        MESSAGE_PRIORITY[_msgid] = _prio
del _group, _prio, _msgid

#: Priority for a message id the table does not know.
_UNLISTED = Priority.BULK
#: Priority for bytes that are not a MAVLink frame at all.
_NOT_MAVLINK = Priority.BULK


def priority_of(data: bytes) -> Priority:
    """The priority of a datagram: the highest of its frames, by message id.

    Commands, acknowledgements, parameter and mission traffic and pilot input
    are `Priority.CONTROL`; liveness and health messages `Priority.STATUS`;
    the state a pilot watches `Priority.TELEMETRY`; everything else (raw
    sensor data, servo and RC echo, debug, unknown ids) `Priority.BULK`.

    Parameters
    ----------
    data : bytes
        One datagram of one or more MAVLink frames.

    Returns
    -------
    Priority
    """
    best = None
    for frame in split_frames(data):
        msgid = frame_msgid(frame)
        p = MESSAGE_PRIORITY.get(msgid, _UNLISTED) if msgid is not None else _NOT_MAVLINK
        if best is None or p > best:
            best = p
    return _NOT_MAVLINK if best is None else best
