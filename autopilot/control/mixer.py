"""The mixer: a wrench demand [U, tau_x, tau_y, tau_z] to four rotor speeds.

The allocation of the paper's eq. 3 is linear in the squared rotor speeds,
``w = M s`` with ``s_i = Omega_i^2``, so an unsaturated demand is met exactly
by ``s = M^-1 w``.  A demand the rotors cannot give is cut back in a fixed
order of priority (what matters most for not falling out of the sky first):

1. **roll/pitch torque** is kept whole if it fits at all: the collective is
   shifted (up or down, as little as possible) so that the roll/pitch
   differential lies inside the rotor limits -- thrust yields to attitude;
2. **yaw torque** is then scaled down by the largest factor in [0, 1] that
   keeps every rotor inside its limits at that collective -- yaw is given up
   first, before thrust or roll/pitch;
3. only when the roll/pitch differential alone is wider than the rotors'
   range is it **scaled down** (keeping its direction), with yaw dropped and
   the collective placed where the scaled differential fits.

The limits are the rotor-speed limits ``[speed_min_rad_s, speed_max_rad_s]``
of :class:`sim.params.Rotors`, applied to ``Omega^2``.

Non-finite demands never reach the rotors: a NaN collective is replaced by
the hover thrust ``m g``, a NaN torque by zero, and infinities (and finite
values beyond 1e6 times the reachable wrench) are clipped to that bound
before the priority cut, so no arithmetic overflows; every such case sets
``saturated``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.euler_model import EulerModelParams
from sim.params import Vehicle

from .linearize import allocation_matrix
from sim.kernel_cache import njit

__all__ = ["Mixer", "MixerResult"]

# relative slack used when deciding whether the mixer changed anything
_REL_TOL = 1e-12


@dataclass(frozen=True, slots=True)
class MixerResult:
    """What the mixer made of one wrench demand.

    Attributes
    ----------
    rotor_speed_rad_s : (4,) ndarray
        Rotor-speed commands, within ``[speed_min_rad_s, speed_max_rad_s]``.
    wrench_applied : (4,) ndarray
        ``[U (N), tau_x, tau_y, tau_z (N m)]`` those speeds produce.
    saturated : bool
        True when the demand was changed in any way (non-finite, collective
        shifted, yaw or roll/pitch scaled).
    collective_shift_n : float
        Applied minus demanded collective thrust, N (0 when unsaturated).
    yaw_scale : float
        Fraction of the demanded yaw torque that was applied, in [0, 1].
    roll_pitch_scale : float
        Fraction of the demanded roll/pitch torque that was applied, in [0, 1].
    """

    rotor_speed_rad_s: np.ndarray
    wrench_applied: np.ndarray
    saturated: bool
    collective_shift_n: float = 0.0
    yaw_scale: float = 1.0
    roll_pitch_scale: float = 1.0


class Mixer:
    """Exact allocation with attitude-first saturation (see the module docstring).

    Parameters
    ----------
    vehicle : sim.params.Vehicle
        Supplies ``C_f``, ``C_r``, ``d``, the mass and gravity (for the NaN
        fallback) and the rotor-speed limits.

    Examples
    --------
    >>> mixer = Mixer(vehicle)                      # doctest: +SKIP
    >>> out = mixer.mix([m * g, 0.0, 0.01, 0.0])     # doctest: +SKIP
    >>> out.rotor_speed_rad_s, out.saturated         # doctest: +SKIP
    """

    def __init__(self, vehicle: Vehicle):
        if not isinstance(vehicle, Vehicle):
            raise TypeError(f"vehicle: must be a sim.params.Vehicle, got {type(vehicle).__name__}")
        self.vehicle = vehicle
        p = EulerModelParams.from_vehicle(vehicle)
        self.allocation = allocation_matrix(p)
        self.allocation_inv = np.linalg.inv(self.allocation)
        self.speed_min_rad_s = float(vehicle.rotors.speed_min_rad_s)
        self.speed_max_rad_s = float(vehicle.rotors.speed_max_rad_s)
        self._s_min = self.speed_min_rad_s**2
        self._s_max = self.speed_max_rad_s**2
        self.hover_thrust_n = p.mass_kg * p.gravity_m_s2
        # columns of M^-1: the squared-speed pattern of each wrench component
        self._col_u = self.allocation_inv[:, 0].copy()
        self._col_rp = self.allocation_inv[:, 1:3].copy()
        self._col_yaw = self.allocation_inv[:, 3].copy()
        if not np.all(self._col_u > 0):
            raise ValueError("vehicle: the allocation must raise every rotor with collective thrust")
        # bounds of the reachable wrench set (used to tame infinities)
        corners = self.allocation @ np.array(
            [[a, b, c, d] for a in (self._s_min, self._s_max) for b in (self._s_min, self._s_max)
             for c in (self._s_min, self._s_max) for d in (self._s_min, self._s_max)]
        ).T  # fmt: skip
        self.wrench_bound = np.abs(corners).max(axis=1)
        self._clip_bound = 1e6 * self.wrench_bound
        # everything the compiled mix needs, in one array (see _mix)
        self._table = np.ascontiguousarray(
            np.column_stack([self.allocation, self._col_u, self._col_rp, self._col_yaw, self._clip_bound])
        )

    # ------------------------------------------------------------ helpers
    @property
    def table(self) -> np.ndarray:
        """What the compiled mix reads, one (4, 9) array: the allocation, ``M^-1``'s columns, the clip bounds."""
        return self._table

    def rotor_speed_to_wrench(self, rotor_speed_rad_s) -> np.ndarray:
        """``[U, tau_x, tau_y, tau_z]`` of the given rotor speeds (rad/s)."""
        o = np.asarray(rotor_speed_rad_s, dtype=float)
        if o.shape != (4,):
            raise ValueError(f"rotor_speed_rad_s: must have shape (4,), got {o.shape}")
        return self.allocation @ (o * o)

    def _collective_interval(self, s_diff: np.ndarray) -> tuple[float, float]:
        """Collective thrusts U for which ``col_u U + s_diff`` lies inside the limits."""
        return _collective_interval(self._col_u, np.asarray(s_diff, dtype=float), self._s_min, self._s_max)

    def _roll_pitch_scale_limit(self, s_rp: np.ndarray) -> float:
        """Largest beta in [0, 1] for which some collective fits ``beta * s_rp``.

        Feasible iff for every pair (i, j):
        ``(s_min - beta r_i) / c_i <= (s_max - beta r_j) / c_j``.
        """
        return _roll_pitch_scale_limit(self._col_u, np.asarray(s_rp, dtype=float), self._s_min, self._s_max)

    # ------------------------------------------------------------ the mix
    def mix(self, wrench) -> MixerResult:
        """Rotor speeds for an absolute wrench demand.

        Parameters
        ----------
        wrench : (4,) array_like
            ``[U (N), tau_x, tau_y, tau_z (N m)]``, body FLU, absolute (the
            hover demand is ``[m g, 0, 0, 0]``).  May contain NaN or inf.

        Returns
        -------
        MixerResult
        """
        if type(wrench) is np.ndarray and wrench.dtype == np.float64 and wrench.shape == (4,):
            w = wrench  # the kernel does not write to it
        else:
            w = np.array(wrench, dtype=float, copy=True).reshape(-1)
            if w.shape != (4,):
                raise ValueError(f"wrench: must have 4 elements [U, tau_x, tau_y, tau_z], got shape {w.shape}")
        speeds = np.empty(4)
        applied = np.empty(4)
        saturated, shift, alpha, beta = _mix(w, self._table, self._s_min, self._s_max, self.hover_thrust_n,
                                             speeds, applied)  # fmt: skip
        return MixerResult(speeds, applied, saturated, shift, alpha, beta)

    __call__ = mix


# ---------------------------------------------------------------------------
# Compiled kernels (one call per sample: numpy's per-call overhead on (4,)
# arrays, ~1 us per reduction, was most of the mixer's 13 us)
# ---------------------------------------------------------------------------

# error_model="numpy": a ratio with a zero denominator is +-inf (which min()
# discards), as under np.errstate(divide="ignore"), not ZeroDivisionError.
_jit = njit(error_model="numpy")


@_jit
def _collective_interval(col_u, s_diff, s_min, s_max):
    low = -math.inf
    high = math.inf
    for i in range(4):
        low = max(low, (s_min - s_diff[i]) / col_u[i])
        high = min(high, (s_max - s_diff[i]) / col_u[i])
    return low, high


@_jit
def _roll_pitch_scale_limit(c, s_rp, s_min, s_max):
    beta = 1.0
    for i in range(4):
        for j in range(4):
            slope = s_rp[j] * c[i] - s_rp[i] * c[j]
            if slope > 0.0:
                beta = min(beta, (s_max * c[i] - s_min * c[j]) / slope)
    return max(beta, 0.0)


@_jit
def _mix(w_in, table, s_min, s_max, hover_thrust, speeds, applied):
    """The mix of the module docstring, written into ``speeds`` and ``applied``.

    ``table`` (4, 9) holds, by columns, the allocation M (0-3), the columns
    of M^-1 for the collective (4), roll/pitch (5-6) and yaw (7), and the
    clip bound of each wrench component (8).  Returns (saturated, collective
    shift, yaw scale, roll/pitch scale).
    """
    scratch = np.empty((5, 4))
    w, s_rp, s_yaw, s, s0 = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4]
    saturated = False
    for i in range(4):
        w[i] = w_in[i]
        if not abs(w[i]) <= table[i, 8]:  # NaN, inf or absurdly large
            saturated = True
    if saturated:
        if math.isnan(w[0]):
            w[0] = hover_thrust
        for i in range(1, 4):
            if math.isnan(w[i]):
                w[i] = 0.0
        for i in range(4):
            w[i] = min(max(w[i], -table[i, 8]), table[i, 8])
    u_demand = w[0]
    col_u = table[:, 4]
    fits = True
    for i in range(4):
        s_rp[i] = table[i, 5] * w[1] + table[i, 6] * w[2]
        s_yaw[i] = table[i, 7] * w[3]
        s[i] = col_u[i] * u_demand + s_rp[i] + s_yaw[i]
        if not (s[i] >= s_min and s[i] <= s_max):
            fits = False
    shift = 0.0
    alpha = 1.0
    beta = 1.0
    if not fits:
        # the priority cut
        saturated = True
        low, high = _collective_interval(col_u, s_rp, s_min, s_max)
        if low > high:
            # 3. roll/pitch wider than the rotors' range: scale it, drop yaw
            beta = _roll_pitch_scale_limit(col_u, s_rp, s_min, s_max)
            for i in range(4):
                s_rp[i] = beta * s_rp[i]
            alpha = 0.0
            low, high = _collective_interval(col_u, s_rp, s_min, s_max)
            if low > high:  # rounding at the edge: take the midpoint
                low = high = 0.5 * (low + high)
        # 1. collective as close to the demand as the roll/pitch differential allows
        u = min(max(u_demand, low), high)
        for i in range(4):
            s0[i] = col_u[i] * u + s_rp[i]
        if alpha > 0.0 and w[3] != 0.0:
            # 2. the largest share of yaw that fits at this collective
            for i in range(4):
                y = s_yaw[i]
                if y > 0.0:
                    alpha = min(alpha, (s_max - s0[i]) / y)
                elif y < 0.0:
                    alpha = min(alpha, (s_min - s0[i]) / y)
            alpha = min(max(alpha, 0.0), 1.0)
        for i in range(4):
            s[i] = min(max(s0[i] + alpha * s_yaw[i], s_min), s_max)
    for i in range(4):
        speeds[i] = math.sqrt(s[i])
        acc = 0.0
        for j in range(4):
            acc += table[i, j] * s[j]
        applied[i] = acc
    if not fits:
        shift = applied[0] - u_demand
    return saturated, shift, alpha, beta
