"""The Python client tests' vehicle: one autopilot a module shares, a real process or in-process.

Both kinds are ``quad-autopilot`` with the same options (the position
sensor, a 50 m fence, ``--speedup 5``), sending to two ground-station ports:
the tests' own `VehicleClient` listens on the first (one per test), the
subprocesses under test (``quad-mission``, the examples) on the second.
"""

from __future__ import annotations

import asyncio

from groundstation.client import VehicleClient
from tests.processes import START_TIMEOUT_S, free_udp_port

SPEEDUP = 5

#: Timeouts the vehicle counts in simulated time (5x the wall clock here) while the clients pace their streams
#: and steps by the wall clock: a loaded machine's scheduling stall must not pass for a lost stream, nor the
#: seconds between arming and the mission start for "no takeoff" (COM_DISARM_PRFLT).  Simulated seconds.
RELAXED = {"COM_OF_LOSS_T": 5.0, "COM_RC_LOSS_T": 5.0, "COM_DISARM_PRFLT": 120.0}


def start_autopilot(kind, workdir):
    """``kind`` (`AutopilotSubprocess` or `InProcessAutopilot`) started as these tests' vehicle, timeouts relaxed.

    It gets ``test_url`` and ``tool_url`` (where the tests' clients and the tools under test listen) and ``workdir``.
    """
    test_port, tool_port = free_udp_port(), free_udp_port()
    # a 50 m fence (PX4's is off by default): the fence tests judge missions against one
    ap = kind(workdir, test_port, "--position-sensor", "--mavlink", f"udpout:127.0.0.1:{tool_port}",
              "--fault", "GF_MAX_HOR_DIST=50@0", "--fault", "GF_MAX_VER_DIST=30@0", speedup=SPEEDUP)  # fmt: skip
    ap.test_url = f"udpin:127.0.0.1:{test_port}"
    ap.tool_url = f"udpin:127.0.0.1:{tool_port}"
    ap.workdir = workdir
    try:
        asyncio.run(_relax_timeouts(ap))
    except BaseException:
        ap.stop()
        raise
    return ap


async def _relax_timeouts(ap) -> None:
    async with await VehicleClient.connect(ap.test_url, timeout_s=START_TIMEOUT_S) as vehicle:
        for name, value in RELAXED.items():
            await vehicle.set_param(name, value)


async def connect(ap) -> VehicleClient:
    assert ap.alive(), ap.stderr()
    return await VehicleClient.connect(ap.test_url, timeout_s=START_TIMEOUT_S)
