"""The ground-rest clamp: an estimate at the landing-gear height rests on the ground.

The hover model knows no ground: a vehicle resting with its rotors stopped
would fall through the floor in the prediction, its height variance would
grow without bound (the ultrasonic is below its minimum range there), and
the model, which reads a tilt as a horizontal acceleration, would walk the
position estimate metres away in half a minute on the ground.  On the
measured thrust the filter also knows whether anything lifts the vehicle off
(the accelerometer feels it), so until something does the ground holds its
vertical velocity and ``dz`` too (PX4's EKF2 fuses zero velocity at rest).
"""

from __future__ import annotations

__all__ = ["GROUND_HELD_BAND_M", "GROUND_LIFT_M_S2", "GROUND_SLIDE_STD_M_S", "GROUND_STD_M", "GROUND_TOLERANCE_M",
           "hold_on_ground", "resting"]

GROUND_TOLERANCE_M = 1e-3  # a height estimate this close to the landing-gear height rests on the ground
GROUND_STD_M = 0.01  # sigma of the height while resting (gear and ground compliance)
GROUND_SLIDE_STD_M_S = 0.01  # sigma of the horizontal velocity while resting (the legs do not slide)
#: a predicted climb acceleration below this (on the measured thrust) leaves the vehicle on the ground, m/s^2:
#: 20 times the accelerometer's noise and bias at rest (0.014 and 0.02 m/s^2), 5 % of g
GROUND_LIFT_M_S2 = 0.3
#: held on the ground (see hold_on_ground), an estimate this close to the landing-gear height still rests there, m
#: (a height reading's update lifts it a few millimetres: it is not a lift-off)
GROUND_HELD_BAND_M = 0.05


def resting(z_m: float, ground_z_m: float, held: bool = False) -> bool:
    """Whether a height estimate ``z_m`` rests on the ground at the landing-gear height ``ground_z_m`` (``held``:
    the ground held it at the last prediction, within :data:`GROUND_HELD_BAND_M`)."""
    return z_m <= ground_z_m + (GROUND_HELD_BAND_M if held else GROUND_TOLERANCE_M)


def hold_on_ground(x, p, xy: tuple[float, float] | None, ground_z_m: float, propagate: bool,
                   lift_m_s2: float | None = None, dz_index: int = -1) -> bool:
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

    On the measured thrust (``accel_thrust``), while the predicted vertical
    acceleration ``lift_m_s2`` (None: not measured) is below
    :data:`GROUND_LIFT_M_S2`, the ground also holds the vertical velocity at
    zero (sigma :data:`GROUND_SLIDE_STD_M_S`) and ``dz`` (state ``dz_index``,
    -1: none) learns nothing there, its correlations cut: stopping only a
    descent kept the noise's upward half, the height readings kept pulling
    it down, and ``dz`` walked to -0.9 to -1.7 m/s^2 in 8 s at rest, which
    the next take-off flew with.  The commanded thrust cannot tell a lift
    by hands from none, so without ``accel_thrust`` only descents stop.
    Held, the estimate rests on the ground within :data:`GROUND_HELD_BAND_M`
    at the next prediction (:func:`resting`).  Returns whether it is held.
    """
    held = lift_m_s2 is not None and lift_m_s2 < GROUND_LIFT_M_S2
    x[2] = ground_z_m
    if x[5] < 0.0 or held:
        x[5] = 0.0
    x[3] = x[4] = 0.0
    if xy is not None:
        x[0], x[1] = xy
    if not propagate:
        return held
    for i, std in ((2, GROUND_STD_M), (3, GROUND_SLIDE_STD_M_S), (4, GROUND_SLIDE_STD_M_S)):
        p[i, :] = 0.0
        p[:, i] = 0.0
        p[i, i] = std**2
    if held:
        p[5, :] = 0.0
        p[:, 5] = 0.0
        p[5, 5] = GROUND_SLIDE_STD_M_S**2
        if dz_index >= 0:
            var = p[dz_index, dz_index]
            p[dz_index, :] = 0.0
            p[:, dz_index] = 0.0
            p[dz_index, dz_index] = var
    if xy is not None:
        for i in (0, 1):
            var = p[i, i]
            p[i, :] = 0.0
            p[:, i] = 0.0
            p[i, i] = var
    return held
