"""The ground-rest clamp: an estimate at the landing-gear height rests on the ground.

The hover model knows no ground: a vehicle resting with its rotors stopped
would fall through the floor in the prediction, its height variance would
grow without bound (the ultrasonic is below its minimum range there), and
the model, which reads a tilt as a horizontal acceleration, would walk the
position estimate metres away in half a minute on the ground.
"""

from __future__ import annotations

__all__ = ["GROUND_SLIDE_STD_M_S", "GROUND_STD_M", "GROUND_TOLERANCE_M", "hold_on_ground", "resting"]

GROUND_TOLERANCE_M = 1e-3  # a height estimate this close to the landing-gear height rests on the ground
GROUND_STD_M = 0.01  # sigma of the height while resting (gear and ground compliance)
GROUND_SLIDE_STD_M_S = 0.01  # sigma of the horizontal velocity while resting (the legs do not slide)


def resting(z_m: float, ground_z_m: float) -> bool:
    """Whether a height estimate ``z_m`` rests on the ground at the landing-gear height ``ground_z_m``."""
    return z_m <= ground_z_m + GROUND_TOLERANCE_M


def hold_on_ground(x, p, xy: tuple[float, float] | None, ground_z_m: float, propagate: bool) -> None:
    """The ground holds the vehicle up (``x`` and, when ``propagate``, ``p`` in place).

    At or below the landing-gear height the estimate rests on the
    ground: ``z`` is the landing-gear height (sigma
    :data:`GROUND_STD_M`, uncorrelated), it does not descend, and it
    does not slide (horizontal velocity zero, sigma
    :data:`GROUND_SLIDE_STD_M_S`; the horizontal position ``xy`` it
    had before this prediction, if it rested then too, its variance
    kept and its correlations cut).  Without this the estimate never
    looks settled before take-off, and the hover model turns the IMU's
    tilt error into a horizontal acceleration (thrust equal to the
    weight, which the ground carries now).
    """
    x[2] = ground_z_m
    if x[5] < 0.0:
        x[5] = 0.0
    x[3] = x[4] = 0.0
    if xy is not None:
        x[0], x[1] = xy
    if not propagate:
        return
    for i, std in ((2, GROUND_STD_M), (3, GROUND_SLIDE_STD_M_S), (4, GROUND_SLIDE_STD_M_S)):
        p[i, :] = 0.0
        p[:, i] = 0.0
        p[i, i] = std**2
    if xy is not None:
        for i in (0, 1):
            var = p[i, i]
            p[i, :] = 0.0
            p[:, i] = 0.0
            p[i, i] = var
