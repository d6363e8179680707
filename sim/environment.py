"""Gravity's companions: wind (mean plus turbulence) and tosses.

A *toss* is an impulsive disturbance, a rectangular pulse of force (K0) and
torque (body) lasting ``toss_duration_s``, as when the experimenters of the
paper slapped the hovering vehicle.  Tosses come from a schedule, at random
(Poisson, ``toss_rate_per_s``), or both.

Turbulence is a first-order Gauss-Markov gust per axis with standard deviation
``turbulence_sigma_m_s`` and correlation time ``turbulence_time_constant_s``
(a Dryden spectrum reduced to its first-order part), integrated exactly.
Every random draw comes from the ``np.random.Generator`` handed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .params import Environment as EnvironmentParams


class Disturbance(NamedTuple):
    """What the environment does to the vehicle during one plant step."""

    wind_m_s: np.ndarray  # (3,) air velocity, K0 z-up
    force_n: np.ndarray  # (3,) external force, K0 z-up
    torque_n_m: np.ndarray  # (3,) external torque, body FLU


@dataclass(frozen=True)
class Toss:
    """One scheduled toss: a pulse starting at ``time_s``."""

    time_s: float
    force_n: tuple[float, float, float] = (0.0, 0.0, 0.0)  # K0
    torque_n_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # body FLU
    duration_s: float = 0.05

    def __post_init__(self):
        if not (math.isfinite(self.time_s) and self.time_s >= 0):
            raise ValueError(f"time_s: must be a finite number >= 0, got {self.time_s!r}")
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"duration_s: must be a finite number > 0, got {self.duration_s!r}")


_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


class WindAndTosses:
    """The environment model the plant is handed.

    Parameters
    ----------
    params : sim.params.Environment
        Mean wind, turbulence and random-toss figures.
    rng : np.random.Generator
        The only source of randomness.
    schedule : sequence of Toss, optional
        Tosses at given times, in addition to the random ones.
    """

    def __init__(self, params: EnvironmentParams, rng: np.random.Generator, schedule=()):
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng: must be a numpy.random.Generator, got {type(rng).__name__}")
        self.params = params
        self._rng = rng
        self._mean = np.asarray(params.wind_mean_m_s, dtype=float)
        self._gust = np.zeros(3)
        self._pending = sorted(schedule, key=lambda t: t.time_s)
        self._active: list[tuple[float, np.ndarray, np.ndarray]] = []  # (end time, force, torque)
        self.tosses_applied = 0
        self._calm = (
            not np.any(self._mean) and params.turbulence_sigma_m_s == 0 and params.toss_rate_per_s == 0
        )

    def reconfigure(self, params: EnvironmentParams) -> None:
        """New wind and toss figures from now on (the gust state is kept)."""
        self.params = params
        self._mean = np.asarray(params.wind_mean_m_s, dtype=float)
        self._calm = (
            not np.any(self._mean) and params.turbulence_sigma_m_s == 0 and params.toss_rate_per_s == 0
        )

    def _random_toss(self, time_s: float) -> None:
        p = self.params
        direction = self._rng.standard_normal(6)
        torque = direction[:3] / (np.linalg.norm(direction[:3]) or 1.0) * p.toss_torque_n_m
        force = direction[3:] / (np.linalg.norm(direction[3:]) or 1.0) * p.toss_force_n
        self._active.append((time_s + p.toss_duration_s, force, torque))
        self.tosses_applied += 1

    def calm_until_s(self) -> float:
        """Start time before which every step is calm, as far as is known now.

        For a step starting at ``time_s`` below this, :meth:`sample` returns
        zero wind, force and torque, draws no random number and changes
        nothing, so a caller may skip it (the plant's batched steps do).
        ``-inf`` while there is wind, turbulence, random tosses or a toss
        acting; the next scheduled toss's start when only those are due;
        ``inf`` when nothing will ever come.
        """
        if not self._calm or self._active:
            return -math.inf
        return self._pending[0].time_s if self._pending else math.inf

    def sample(self, time_s: float, dt_s: float) -> Disturbance:
        """Wind, force and torque over the step ``[time_s, time_s + dt_s)``."""
        if self._calm and not self._pending and not self._active:
            return Disturbance(_ZERO3, _ZERO3, _ZERO3)
        p = self.params
        while self._pending and self._pending[0].time_s <= time_s:
            t = self._pending.pop(0)
            self._active.append(
                (t.time_s + t.duration_s, np.asarray(t.force_n, float), np.asarray(t.torque_n_m, float))
            )
            self.tosses_applied += 1
        if p.toss_rate_per_s > 0 and self._rng.random() < -math.expm1(-p.toss_rate_per_s * dt_s):
            self._random_toss(time_s)
        force = np.zeros(3)
        torque = np.zeros(3)
        if self._active:
            self._active = [a for a in self._active if a[0] > time_s]
            for _, f, m in self._active:
                force += f
                torque += m
        if p.turbulence_sigma_m_s > 0:
            a = math.exp(-dt_s / p.turbulence_time_constant_s)
            self._gust = a * self._gust + p.turbulence_sigma_m_s * math.sqrt(1 - a * a) * self._rng.standard_normal(3)
            wind = self._mean + self._gust
        else:
            wind = self._mean
        return Disturbance(wind, force, torque)


class Calm:
    """No wind, no tosses: an environment for tests that want none."""

    tosses_applied = 0

    def calm_until_s(self) -> float:
        """Always calm: ``inf`` (see :meth:`WindAndTosses.calm_until_s`)."""
        return math.inf

    def sample(self, time_s: float, dt_s: float) -> Disturbance:
        return Disturbance(_ZERO3, _ZERO3, _ZERO3)
