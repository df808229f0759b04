"""The open-loop brake of the paper's experiment (section IV-A, Fig. 3): a clipped sinusoidal torque, both wheels.

Used by ``scripts/open_loop.py`` (the graph, this torque answering each lockstep step) and by
``scripts/calibrate_online.py`` (the same rolls in process, for the online calibration of sigma).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ebrake_common.actuator import load_actuator


@dataclass(frozen=True)
class SinusoidBrake:
    """Open-loop brake torque T(t) = clip(bias + amplitude sin(2 pi frequency t), 0, max_torque), both wheels.

    The defaults are sized for the wet runway and the P180 model (``config/p180.yaml``;
    the figures are recomputed in the report): the peak friction torque per wheel
    r mu* F_z(v) is 3.06 kN m at 50 m/s (lift carries 30 % of the weight) and 4.38 kN m at
    5 m/s. 900 N m is r mu F_z at slip 0.010 (50 m/s) to 0.006 (5 m/s), just above free
    rolling; 4.5 kN m exceeds the peak at every speed, so every cycle crosses lambda* and,
    past it, the excess torque locks the wheel within about 0.1 s; the wheel spins up again
    once T falls below r mu(1) F_z = 1.95 to 2.79 kN m. At 1 Hz the 11.9 s roll from 50 to
    5 m/s holds about 12 cycles, the peak rate 2 pi f amplitude = 11.3 kN m/s stays under
    the actuator's 40 kN m/s rate limit, and 1 Hz is far below its 8 Hz bandwidth, so the
    applied torque follows the command.

    Parameters
    ----------
    bias : float
        Mean torque, N m, >= 0.
    amplitude : float
        Torque amplitude, N m, >= 0.
    frequency : float
        Frequency f, Hz, > 0.
    max_torque : float
        Upper clip, N m, > 0; default the actuator's maximum torque.
    """

    bias: float = 2700.0
    amplitude: float = 1800.0
    frequency: float = 1.0
    max_torque: float = field(default_factory=lambda: load_actuator().max_torque)

    def __post_init__(self) -> None:
        for name, value, ok, allowed in (
            ("bias", self.bias, self.bias >= 0.0, ">= 0 N m"),
            ("amplitude", self.amplitude, self.amplitude >= 0.0, ">= 0 N m"),
            ("frequency", self.frequency, self.frequency > 0.0, "> 0 Hz"),
            ("max_torque", self.max_torque, self.max_torque > 0.0, "> 0 N m"),
        ):
            if not (math.isfinite(value) and ok):
                raise ValueError(f"SinusoidBrake.{name} must be a finite number {allowed}, got {value!r}")

    def torque(self, t: float) -> float:
        """Commanded torque per wheel at sim time ``t`` (s), N m."""
        raw = self.bias + self.amplitude * math.sin(2.0 * math.pi * self.frequency * t)
        return min(max(raw, 0.0), self.max_torque)
