"""The process around the onboard software: the simulated vehicle (autopilot + world + radio), pacing,
logs, the headless flight and the quad-autopilot / quad-sim / quad-log command lines. The one place that
joins the onboard code and the simulated world."""
