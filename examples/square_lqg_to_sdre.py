"""Fly a 3 m square at 3 m, LQG for the first half and SDRE for the second; print each one's tracking error.

Needs an autopilot with the position sensor::

    quad-autopilot --position-sensor &
    python examples/square_lqg_to_sdre.py [--connect udpin:0.0.0.0:14550] [--side 3] [--json]

Tracking error: the distance from the vehicle (LOCAL_POSITION_NED, 20 Hz) to
the straight side it is flying, from the moment a corner is commanded
(DO_REPOSITION) until the vehicle is within 0.3 m of it.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math

from groundstation.client import VehicleClient


def segment_distance(p, a, b) -> float:
    """Distance from point p to the segment a-b (3-D, m)."""
    ab = [b[i] - a[i] for i in range(3)]
    denom = sum(v * v for v in ab) or 1.0
    t = max(0.0, min(1.0, sum(ab[i] * (p[i] - a[i]) for i in range(3)) / denom))
    return math.dist(p, [a[i] + t * ab[i] for i in range(3)])


async def fly_side(vehicle: VehicleClient, a, b, errors: list[float], timeout_s: float = 30.0) -> None:
    """Command corner b and sample the distance to side a-b until the vehicle is there."""
    await vehicle.goto_local(*b)

    async def sample():
        async for msg in vehicle.messages("LOCAL_POSITION_NED"):
            errors.append(segment_distance((msg.x, msg.y, msg.z), a, b))

    sampler = asyncio.create_task(sample())
    try:
        await vehicle.wait_for(lambda s: s.position_ned_m is not None and math.dist(s.position_ned_m, b) < 0.3,
                               timeout_s, f"corner {b}")  # fmt: skip
    finally:
        sampler.cancel()


async def main(url: str, side_m: float, alt_m: float, as_json: bool) -> dict:
    async with await VehicleClient.connect(url, timeout_s=30) as vehicle:
        await vehicle.set_controller("lqg")
        await vehicle.arm(wait_ready_s=60)
        await vehicle.takeoff(alt_m)
        await vehicle.wait_altitude(alt_m, tolerance_m=0.2, timeout_s=60)
        n0, e0, _ = vehicle.state.position_ned_m
        d = -alt_m
        corners = [(n0, e0, d), (n0 + side_m, e0, d), (n0 + side_m, e0 + side_m, d), (n0, e0 + side_m, d), (n0, e0, d)]
        errors = {"LQG": [], "SDRE": []}
        for k in range(4):
            if k == 2:  # half-way: switch (QP_CTRL; the autopilot hands over without a jump)
                await vehicle.set_controller("sdre")
                await vehicle.wait_for(lambda s: s.controller is not None and s.controller.name == "SDRE", 10,
                                       "controller SDRE")  # fmt: skip
            name = vehicle.state.controller.name
            await fly_side(vehicle, corners[k], corners[k + 1], errors[name])
        await vehicle.land()
        await vehicle.wait_disarmed(timeout_s=60)
    result = {
        name: {"samples": len(e), "max_m": max(e), "rms_m": math.sqrt(sum(v * v for v in e) / len(e))}
        for name, e in errors.items()
    }
    if as_json:
        print(json.dumps(result, indent=2))
    else:
        for name, r in result.items():
            print(f"{name}: tracking error max {r['max_m']:.3f} m, RMS {r['rms_m']:.3f} m ({r['samples']} samples)")
    return result


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--connect", default="udpin:0.0.0.0:14550", metavar="URL")
    p.add_argument("--side", type=float, default=3.0, metavar="M", help="side of the square (m)")
    p.add_argument("--alt", type=float, default=3.0, metavar="M", help="altitude (m above home)")
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    asyncio.run(main(a.connect, a.side, a.alt, a.json))
