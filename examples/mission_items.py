"""Upload a mission file, fly it, and report each item as the vehicle reaches it.

::

    quad-autopilot --position-sensor &
    python examples/mission_items.py examples/missions/square.waypoints [--connect URL] [--json]

The same as ``quad-mission run`` does, written against the Python API: read
the file, upload it, check it by downloading it back, arm, start, await
each MISSION_ITEM_REACHED, wait for the landing and the auto-disarm.
"""

from __future__ import annotations

import argparse
import asyncio
import json

from groundstation.client import VehicleClient
from groundstation.missions import as_transmitted, read_mission


async def main(path: str, url: str, as_json: bool) -> list[dict]:
    mission = read_mission(path)
    async with await VehicleClient.connect(url, timeout_s=30) as vehicle:
        await vehicle.upload_mission(mission)
        back = await vehicle.download_mission()
        assert back.items == as_transmitted(mission).items, "the vehicle holds another mission than the file's"
        await vehicle.arm(wait_ready_s=60)
        await vehicle.start_mission()
        start = vehicle.state.attitude.time_boot_s
        report = []
        for seq, item in enumerate(mission.items):
            state = await vehicle.wait_mission_item_reached(seq, timeout_s=120)
            report.append({"seq": seq, "command": item.command, "time_s": state.attitude.time_boot_s - start,
                           "position_ned_m": state.position_ned_m})  # fmt: skip
            if not as_json:
                n, e, d = state.position_ned_m
                print(f"item {seq} reached after {report[-1]['time_s']:.1f} s at N {n:.2f} E {e:.2f} D {d:.2f} m")
        await vehicle.wait_landed(timeout_s=60)
        await vehicle.wait_disarmed(timeout_s=30)
    if as_json:
        print(json.dumps(report, indent=2))
    return report


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("file")
    p.add_argument("--connect", default="udpin:0.0.0.0:14550", metavar="URL")
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    asyncio.run(main(a.file, a.connect, a.json))
