"""MAV_CMD_INJECT_FAILURE, as PX4's failure injection, mapped onto the simulator's SIM_* faults.

PX4 answers the command only with ``SYS_FAILURE_EN`` = 1 (DENIED otherwise)
and UNSUPPORTED for a unit/type it cannot simulate.  Here each supported
(FAILURE_UNIT, FAILURE_TYPE) pair sets the SIM_* parameters of the fault it
is (through the parameter store, so the change is announced and reported
like any fault injection); FAILURE_TYPE_OK clears it again.

=================== ============== ==========================================
unit                type           SIM_* change
=================== ============== ==========================================
SENSOR_GPS          OFF            SIM_GPS_FAIL = 1 (no fix)
SENSOR_DISTANCE     OFF            SIM_SONAR_FAIL = 1 (every ranging lost)
SENSOR_ACCEL        STUCK          SIM_ACC_STUCK = 1 (last reading repeated)
SYSTEM_MOTOR        OFF            SIM_ENGINE_FAIL bit of the instance (0: all), SIM_ENGINE_MUL = 0
any of those        OK             the same parameters back to healthy
=================== ============== ==========================================
"""

from __future__ import annotations

import math

from autopilot.wire._dialect import mavlink
from autopilot.mavlink.commands import Command, CommandResult
from autopilot.mavlink.params import ParamStore

M = mavlink
_MOTORS = 4
_SIMPLE = {  # unit -> (failure type that sets it, parameter)
    M.FAILURE_UNIT_SENSOR_GPS: (M.FAILURE_TYPE_OFF, "SIM_GPS_FAIL"),
    M.FAILURE_UNIT_SENSOR_DISTANCE_SENSOR: (M.FAILURE_TYPE_OFF, "SIM_SONAR_FAIL"),
    M.FAILURE_UNIT_SENSOR_ACCEL: (M.FAILURE_TYPE_STUCK, "SIM_ACC_STUCK"),
}


def changes(unit: int, failure_type: int, instance: int) -> list[tuple[str, float]] | str:
    """The SIM_* parameter changes of a failure, or why it is not supported."""
    if unit in _SIMPLE:
        kind, name = _SIMPLE[unit]
        if failure_type == M.FAILURE_TYPE_OK:
            return [(name, 0)]
        if failure_type == kind:
            return [(name, 1)]
        return f"failure type {failure_type} of unit {unit} not simulated"
    if unit == M.FAILURE_UNIT_SYSTEM_MOTOR:
        if not 0 <= instance <= _MOTORS:
            return f"motor instance {instance} outside 0..{_MOTORS}"
        bits = (1 << _MOTORS) - 1 if instance == 0 else 1 << (instance - 1)
        return [("SIM_ENGINE_FAIL", bits), ("SIM_ENGINE_MUL", 0.0)] if failure_type == M.FAILURE_TYPE_OFF else (
            [("SIM_ENGINE_FAIL", 0), ("SIM_ENGINE_MUL", 1.0)] if failure_type == M.FAILURE_TYPE_OK
            else f"failure type {failure_type} of the motors not simulated")  # fmt: skip
    return f"failure unit {unit} not simulated"


def handle_inject_failure(params: ParamStore, cmd: Command) -> CommandResult:
    """MAV_CMD_INJECT_FAILURE: param1 unit, param2 type, param3 instance (0: all)."""
    if int(params.get("SYS_FAILURE_EN")) != 1:
        return CommandResult.denied("Failure injection disabled (set SYS_FAILURE_EN to 1)")
    if not all(math.isfinite(p) for p in (cmd.param1, cmd.param2)):
        return CommandResult.denied("inject failure: unit and type must be given")
    instance = int(cmd.param3) if math.isfinite(cmd.param3) else 0
    plan = changes(int(cmd.param1), int(cmd.param2), instance)
    if isinstance(plan, str):
        return CommandResult.unsupported(plan)
    for name, value in plan:
        result = params.set(name, value)
        if not result.accepted:
            return CommandResult.failed(f"{name}: {result.reason}")
    return CommandResult.accepted()
