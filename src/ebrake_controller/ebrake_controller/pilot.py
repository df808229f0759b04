"""The pilot's brake torque demand over the landing roll: delay, ramp, hold.

After touchdown a pilot (or an autobrake) applies the brakes with some delay and ramps the
pedal to a constant demand; anti-skid then only ever reduces that demand. A demand above
what the runway can transmit (maximum-effort braking) is what exercises the slip
controller on every surface, which is the case the paper studies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PilotDemand:
    """Pilot demand profile per main wheel (both pedals alike).

    Parameters
    ----------
    torque : float
        Demand held after the ramp, N m, finite, >= 0.
    delay : float
        Time after touchdown before the pilot starts braking, s, finite, >= 0.
    ramp_time : float
        Time from zero to ``torque``, s, finite, >= 0 (0: a step).
    """

    torque: float
    delay: float = 0.0
    ramp_time: float = 0.0

    def __post_init__(self) -> None:
        for name, unit in (("torque", "N m"), ("delay", "s"), ("ramp_time", "s")):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and not isinstance(value, bool) and 0.0 <= value < math.inf):
                raise ValueError(f"PilotDemand.{name} must be a finite number >= 0 {unit}, got {value!r}")

    def demand(self, time: float) -> float:
        """Demand at sim time ``time`` since touchdown (s), N m; 0 for a non-finite time."""
        if not math.isfinite(time) or time < self.delay:
            return 0.0
        if self.ramp_time == 0.0 or time >= self.delay + self.ramp_time:
            return float(self.torque)
        return self.torque * (time - self.delay) / self.ramp_time
