"""The physical world of quadpilot: pure, deterministic given a seed, no IO."""
