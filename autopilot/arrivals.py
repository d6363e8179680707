"""The latest reading of each sensor and when it arrived: what the health bits, pre-arm checks and failsafes judge."""

from __future__ import annotations

import math

from sim.readings import BarometerReading, ImuReading, PositionReading, SensorReadings, UltrasonicReading


class LatestReadings:
    """Each sensor's last reading, held until the next, and the sample time it arrived at.

    Attributes
    ----------
    imu, sonar, fix, baro : reading or None
        The last of each (``fix``: the position sensor's, reported as a GPS).
    imu_s, sonar_s, fix_s, baro_s : float
        When each last arrived (-inf before the first).
    sonar_valid_s : float
        When the ultrasonic last gave a range (an echo).
    """

    def __init__(self) -> None:
        self.imu: ImuReading | None = None
        self.sonar: UltrasonicReading | None = None
        self.fix: PositionReading | None = None
        self.baro: BarometerReading | None = None
        self.imu_s = self.sonar_s = self.fix_s = self.baro_s = self.sonar_valid_s = -math.inf

    def note(self, r: SensorReadings | None, time_s: float) -> None:
        """Take what arrived, stamped ``time_s``."""
        if r is None:
            return
        if r.position is not None:
            self.fix, self.fix_s = r.position, time_s
        if r.barometer is not None:
            self.baro, self.baro_s = r.barometer, time_s
        if r.imu is not None:
            self.imu, self.imu_s = r.imu, time_s
        if r.ultrasonic is not None:
            self.sonar, self.sonar_s = r.ultrasonic, time_s
            if r.ultrasonic.range_m is not None:
                self.sonar_valid_s = time_s
