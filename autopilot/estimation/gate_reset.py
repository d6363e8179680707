"""Gate resets: a group the chi-square gate has rejected for ``gate_reset_s`` is taken from its next reading.

A persistent jump (the ground rising under the ultrasonic, a lost estimate)
must not lock the filter out for good.  :class:`GateResets` keeps, per
group, when its run of rejections began and the innovation it began with;
once the run is as long as the group's window it resets the states the
group measures (:meth:`GateResets.reset`).  The IMU gets 15 ms, the others
0.5 s (`DEFAULT_GATE_RESET_S`): the IMU is the attitude reference, and an
unmodelled torque puts the model's attitude off within a sample or two.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

from .kernels import wrap_scalar
from .model import GROUPS, YAW

__all__ = ["DEFAULT_GATE_RESET_S", "GateResets", "gate_reset_windows"]

#: How long the gate may reject every reading of a group before the states it measures are reset to it, s.
#: IMU: the third rejected reading in a row at 100 Hz (one- and two-reading glitches are still rejected).
DEFAULT_GATE_RESET_S = MappingProxyType({"imu": 0.015, "ultrasonic": 0.5, "position": 0.5, "barometer": 0.5})


def gate_reset_windows(gate_reset_s) -> dict[str, float | None]:
    """``gate_reset_s`` as a window (s, or None: never) per group; the argument checked by name."""

    def window(v, where: str):
        if v is None:
            return None
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"gate_reset_s{where}: must be a finite number > 0 or None, got {v!r}")
        return float(v)

    if gate_reset_s is None or isinstance(gate_reset_s, (int, float)):
        w = window(gate_reset_s, "")
        return dict.fromkeys(GROUPS, w)
    if not isinstance(gate_reset_s, Mapping):
        raise ValueError(f"gate_reset_s: must be a number, a mapping by group or None, got {gate_reset_s!r}")
    unknown = set(gate_reset_s) - set(GROUPS)
    if unknown:
        raise ValueError(f"gate_reset_s: unknown group(s) {sorted(unknown)}, expected some of {GROUPS}")
    out = dict(DEFAULT_GATE_RESET_S)
    out.update({g: window(v, f"[{g!r}]") for g, v in gate_reset_s.items()})
    return out


class GateResets:
    """When each group's run of gate rejections began, and the reset that ends a long one.

    Parameters
    ----------
    windows : dict of str to float or None
        How long each group may be rejected before it is reset, s (None: never); :func:`gate_reset_windows`.
    model : EstimatorModel
        The states each group measures and their initial variance.
    dz_index : int
        Index of the ``dz`` state, -1 without.
    reopen : bool
        A height reset also re-opens the vertical velocity's and ``dz``'s variance
        (:attr:`~autopilot.estimation.options.EstimatorOptions.reset_reopen`).
    """

    def __init__(self, windows: dict, model, dz_index: int, reopen: bool):
        self.windows = windows
        self._model = model
        self._states = {g: model.reset_states(g) for g in GROUPS}
        self._dz_index = dz_index
        self._reopen = reopen
        self.clear()

    def clear(self) -> None:
        """Forget every run of rejections."""
        self._since = {g: None for g in GROUPS}
        self._first_nu = {g: None for g in GROUPS}  # the innovation of a rejected run's first reading

    def passed(self, group: str) -> None:
        """``group``'s reading passed the gate: its run of rejections (if any) is over."""
        self._since[group] = None

    def rejected(self, group: str, time_s: float, nu: np.ndarray) -> np.ndarray | None:
        """``group``'s reading (innovation ``nu``) failed the gate at ``time_s``.

        Returns None while the run is shorter than the group's window, else the
        innovation's growth over the run (per s): reset now (:meth:`reset`).
        """
        since = self._since[group]
        if since is None:
            self._since[group] = time_s
            self._first_nu[group] = nu.copy()
            return None
        window = self.windows[group]
        if window is None or time_s - since < window:
            return None
        self._since[group] = None
        return (nu - self._first_nu[group]) / (time_s - since)

    def reset(self, group: str, x: np.ndarray, p: np.ndarray | None, nu: np.ndarray, r: np.ndarray,
              nu_rate: np.ndarray | None = None):  # fmt: skip
        """Take the states ``group`` measures from the measurement itself; re-open the vertical states behind them.

        After a run of gate rejections as long as ``gate_reset_s`` the
        estimate has most likely lost the measurement (an unmodelled push,
        the ground changing height), not the other way round.  Fusing it
        then would be worse than rejecting it: the covariance has grown
        meanwhile, its correlations would turn the jump into a large
        velocity (and ``dz``) correction, and the gate would lock out again.
        So the measured states are set to the measurement (``x += nu`` on
        them: exact, as every row of ``H`` reads one state, plus the gyro
        bias for the rates), their variance to the measurement's and their
        correlations to zero.

        The run also shows that the states driving a measured height were
        wrong: a height measured without its velocity re-opens the vertical
        velocity's variance to at least the square of the innovation's
        growth over the run (``nu_rate``, per s) and its initial variance; a
        measured height or vertical velocity re-opens ``dz``'s to at least
        its initial variance (correlations cut, estimates kept).  Without
        that, a ``dz`` learnt in a steep tilt (the hover model's thrust
        error) and a vertical velocity, both wrong and both confident, made
        the next reading fail the gate again: a height reset every 0.55 s
        and a climb to 5 m after a 50 deg roll
        (``test_a_gate_reset_reopens_the_vertical_channel``).  The other
        states keep their estimate and covariance.

        Returns the new ``(x, p)`` (copies; ``p`` None when given None: a
        fixed covariance stays what it is).
        """
        idx = self._states[group]
        x = x.copy()
        x[idx] += nu
        x[YAW] = wrap_scalar(x[YAW])
        if p is None:
            return x, None
        p = p.copy()
        p[idx, :] = 0.0
        p[:, idx] = 0.0
        p[idx, idx] = np.diag(r)
        measured = idx.tolist()
        initial = self._model.initial_std() ** 2
        reopen = {}  # state index -> variance floor
        if not self._reopen:
            pass
        elif 2 in measured and 5 not in measured:
            rate = 0.0 if nu_rate is None else float(nu_rate[measured.index(2)])
            reopen[5] = max(initial[5], rate * rate)
        if self._dz_index >= 0 and (2 in measured or 5 in measured):
            reopen[self._dz_index] = initial[self._dz_index]
        for i, floor in reopen.items():
            var = max(p[i, i], floor)
            p[i, :] = 0.0
            p[:, i] = 0.0
            p[i, i] = var
        return x, p
