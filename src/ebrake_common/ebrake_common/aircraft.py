"""Aircraft parameters of the landing-roll model, eqs. (1) and (3), and the vertical wheel load.

Sign choice for eq. (3). The paper prints F_z = Q_g (F_g - F_P) with
F_P = -K_P v^2, which makes the load on the wheels *grow* with speed. Lift acts
upward and unloads the gear at speed (the reason braking is weakest right after
touchdown and why aircraft use lift dumpers), and the paper itself calls F_P
"the lifting force". So here F_P = +K_P v^2 with K_P >= 0:

    F_z(v) = max(0, Q_g (M g - K_P v^2))      per main wheel,

the same share Q_g of weight and of lift on each main wheel (the paper's form),
and never negative: above the lift-off speed sqrt(M g / K_P) the wheel is
simply unloaded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ebrake_common.checks import check_number
from ebrake_common.paths import data_dir
from ebrake_common.yamlio import build, read_yaml

DEFAULT_FILE = "p180.yaml"
"""Default aircraft file in the package's ``config/``."""


@dataclass(frozen=True)
class AircraftParams:
    """Aircraft and main-wheel parameters.

    Parameters
    ----------
    mass : float
        Aircraft mass M, kg, > 0.
    wheel_radius : float
        Rolling radius r of a braked main wheel, m, > 0.
    wheel_inertia : float
        Moment of inertia J of one main wheel with its tire and brake rotors, kg m^2, > 0.
    drag_coefficient : float
        K_D of the drag F_D = K_D v^2, N s^2/m^2, >= 0.
    lift_coefficient : float
        K_P of the lift F_P = K_P v^2, N s^2/m^2, >= 0.
    load_share : float
        Q_g, share of weight (and lift) on each of the two main wheels, in (0, 0.5].
    gravity : float
        Gravitational acceleration g, m/s^2, > 0.
    touchdown_speed : float
        Ground speed at touchdown, where braking starts, m/s, > 0.
    name : str
        Label of the parameter set.
    """

    mass: float
    wheel_radius: float
    wheel_inertia: float
    drag_coefficient: float
    lift_coefficient: float
    load_share: float
    gravity: float
    touchdown_speed: float
    name: str = "aircraft"

    def __post_init__(self) -> None:
        owner = type(self).__name__
        check_number(owner, "mass", self.mass, low=0.0, low_open=True, unit="kg")
        check_number(owner, "wheel_radius", self.wheel_radius, low=0.0, low_open=True, unit="m")
        check_number(owner, "wheel_inertia", self.wheel_inertia, low=0.0, low_open=True, unit="kg m^2")
        check_number(owner, "drag_coefficient", self.drag_coefficient, low=0.0, unit="N s^2/m^2")
        check_number(owner, "lift_coefficient", self.lift_coefficient, low=0.0, unit="N s^2/m^2")
        check_number(owner, "load_share", self.load_share, low=0.0, high=0.5, low_open=True)
        check_number(owner, "gravity", self.gravity, low=0.0, low_open=True, unit="m/s^2")
        check_number(owner, "touchdown_speed", self.touchdown_speed, low=0.0, low_open=True, unit="m/s")

    def normal_load(self, speed: float) -> float:
        """Vertical load F_z on one main wheel at ground speed ``speed`` (m/s), N, >= 0 (eq. 3, lift unloading)."""
        load = self.load_share * (self.mass * self.gravity - self.lift_coefficient * speed * speed)
        return load if load > 0.0 else 0.0

    def drag(self, speed: float) -> float:
        """Aerodynamic drag F_D = K_D v^2 at ground speed ``speed`` (m/s), N."""
        return self.drag_coefficient * speed * speed

    def minimum_roll_distance(
        self, peak_friction: float, stop_speed: float, touchdown_speed: float | None = None
    ) -> float:
        """Shortest possible roll from touchdown to ``stop_speed``, m: a lower bound for any brake law.

        No tire force exceeds mu* F_z, so the deceleration is at most
        (2 mu* F_z(v) + K_D v^2) / M; integrating dx = v dv / a(v) from the stop speed to
        the touchdown speed bounds the distance from below, whatever the torque law.

        Parameters
        ----------
        peak_friction : float
            Highest peak friction mu* the wheels can meet, 1, > 0.
        stop_speed : float
            Speed that ends the roll, m/s, >= 0.
        touchdown_speed : float, optional
            Initial speed, m/s; default the aircraft's.
        """
        check_number("minimum_roll_distance", "peak_friction", peak_friction, low=0.0, low_open=True)
        v0 = self.touchdown_speed if touchdown_speed is None else touchdown_speed
        check_number("minimum_roll_distance", "stop_speed", stop_speed, low=0.0, high=v0, unit="m/s")
        # Composite Simpson on a fine grid: the integrand is smooth except where lift unloads
        # the wheels completely, which the clamp of normal_load handles.
        n = 4000
        h = (v0 - stop_speed) / n
        total = 0.0
        for i in range(n + 1):
            v = stop_speed + i * h
            weight = 1.0 if i in (0, n) else (4.0 if i % 2 else 2.0)
            total += weight * v * self.mass / (2.0 * peak_friction * self.normal_load(v) + self.drag(v))
        return total * h / 3.0

    @property
    def lift_off_speed(self) -> float:
        """Speed at which lift carries the whole weight and F_z reaches 0, m/s (inf without lift)."""
        if self.lift_coefficient == 0.0:
            return math.inf
        return math.sqrt(self.mass * self.gravity / self.lift_coefficient)


def default_aircraft_file() -> Path:
    """Path of the default aircraft file (``config/p180.yaml``)."""
    return data_dir("ebrake_common", "config") / DEFAULT_FILE


def load_aircraft(path: str | Path | None = None) -> AircraftParams:
    """Aircraft parameters from the ``aircraft:`` section of an aircraft file.

    Parameters
    ----------
    path : str or Path, optional
        YAML file; default ``config/p180.yaml`` of this package.

    Raises
    ------
    FileNotFoundError, ValueError
        Missing file, malformed YAML, unknown or missing keys, or a value out of range.
    """
    path = Path(path) if path else default_aircraft_file()
    doc = read_yaml(path, "aircraft file")
    where = f"aircraft file {str(path)!r}: aircraft"
    return build(AircraftParams, doc.get("aircraft"), where, name=str(doc.get("name", path.stem)))
