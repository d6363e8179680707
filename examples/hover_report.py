"""Take off, hover, and compare what the vehicle believes with what the simulator knows.

Works without the position sensor (the paper's vehicle: altitude hold only)::

    quad-autopilot &
    python examples/hover_report.py [--connect udpin:0.0.0.0:14550] [--alt 1.5] [--hover 5] [--json]

Prints the altitude estimate, the ultrasonic reading and the true altitude
(SIM_STATE) over the hover, and the controller's solve time.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics

from groundstation.client import VehicleClient


async def main(url: str, alt_m: float, hover_s: float, as_json: bool) -> dict:
    async with await VehicleClient.connect(url, timeout_s=30) as vehicle:
        await vehicle.arm(wait_ready_s=60)
        await vehicle.takeoff(alt_m)
        await vehicle.wait_altitude(alt_m, tolerance_m=0.2, timeout_s=60)
        home_alt = vehicle.state.home.altitude_amsl_m
        est, sonar, truth, solve = [], [], [], []
        t_end = vehicle.state.attitude.time_boot_s + hover_s  # the vehicle's (simulated) clock
        async for msg in vehicle.messages("ATTITUDE"):
            s = vehicle.state
            est.append(s.altitude_m)
            if s.ultrasonic_m is not None:
                sonar.append(s.ultrasonic_m)
            if s.sim is not None:
                truth.append(s.sim.altitude_amsl_m - home_alt)
            if s.controller is not None and s.controller.solve_time_us is not None:
                solve.append(s.controller.solve_time_us)
            if msg.time_boot_ms / 1000.0 >= t_end:
                break
        controller = vehicle.state.controller.name
        await vehicle.land()
        await vehicle.wait_disarmed(timeout_s=60)
    result = {
        "controller": controller,
        "altitude_estimate_m": statistics.fmean(est),
        "ultrasonic_m": statistics.fmean(sonar) if sonar else None,
        "true_altitude_m": statistics.fmean(truth) if truth else None,
        "estimate_minus_truth_max_m": max(abs(e - t) for e, t in zip(est, truth, strict=False)) if truth else None,
        "solve_time_us_median": statistics.median(solve) if solve else None,
        "samples": len(est),
    }
    if as_json:
        print(json.dumps(result, indent=2))
    else:
        for key, value in result.items():
            print(f"{key:28s} {value:.3f}" if isinstance(value, float) else f"{key:28s} {value}")
    return result


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--connect", default="udpin:0.0.0.0:14550", metavar="URL")
    p.add_argument("--alt", type=float, default=1.5, metavar="M")
    p.add_argument("--hover", type=float, default=5.0, metavar="S", help="simulated seconds of hover")
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    asyncio.run(main(a.connect, a.alt, a.hover, a.json))
