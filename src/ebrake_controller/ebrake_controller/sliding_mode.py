r"""Sliding mode wheel-slip control law with a boundary layer and an optional conditional integrator.

In the spirit of de Castro, Araujo and Freitas, "Wheel slip control of EVs based on sliding
mode technique with conditional integrators" (IEEE TIE, 2013), the controller the paper
(section IV-B) uses, derived here for the aircraft model of eqs. (1)-(3).

Slip dynamics
-------------
For one braked wheel with slip lambda = (v - r w) / v (v > 0),

.. math::

    \dot\lambda = \frac{1}{v}\left[(1 - \lambda)\dot v - r\dot w\right],

and with eq. (1), J w' = r F_x - T_b, F_x = mu(lambda) F_z(v), M v' = -F_x,L - F_x,R - K_D v^2:

.. math::

    \dot\lambda = f(\lambda, v) + b(v)\,T_b, \qquad
    f = \frac{1}{v}\left[(1-\lambda)\dot v - \frac{r^2}{J}\mu(\lambda)F_z(v)\right], \qquad
    b = \frac{r}{J v} > 0.

More brake torque always raises the slip (b > 0); the drift f holds the unknown friction.

Sliding variable and reaching law
---------------------------------
With the slip error e = lambda - lambda_ref, the sliding variable is

.. math::

    s = e + k_i\sigma, \qquad \dot\sigma = -k_i\sigma + \phi\,\mathrm{sat}(s/\phi),

the conditional integrator of Seshagiri and Khalil used by de Castro et al.: inside the
boundary layer |s| < phi it reads sigma' = e, a plain integral of the error, and outside it
|k_i sigma| stays below phi, so it cannot wind up during reaching. k_i = 0 gives s = e.
The target dynamics are the reaching law

.. math::

    \dot s = -k\,\mathrm{sat}(s/\phi).

With the set point piecewise constant, s' = f + b T_b + k_i sigma', so

.. math::

    T_b = T_{eq} - \frac{J v}{r}\left[k\,\mathrm{sat}(s/\phi) + k_i\dot\sigma\right], \qquad
    T_{eq} = -\frac{\hat f}{b} = r\hat F_x - \frac{J}{r}(1-\lambda)\hat{\dot v}.

Equivalent control from the estimated friction
----------------------------------------------
T_eq needs the tire force r F_x = r mu F_z at the friction the wheel is using now. It is
the friction reconstructed from the wheel dynamics (section III), r mu^ F_z = T_b,meas +
J w'^, from the measured applied torque and the filtered wheel acceleration
(:mod:`ebrake_controller.friction_observer`), and the deceleration is eq. (1) at those
forces, v'^ = -(F^_x,L + F^_x,R + K_D v^2) / M. Neither the friction curve nor the
vertical load model enters (F_z cancels), so T_eq holds on any surface. Because r F_x =
T_b + J w' exactly, T_eq - T_b = -(J v / r) lambda': the law is also the incremental form
T_b,cmd = T_b,meas - (J v / r) (lambda' + k sat(s / phi) + k_i sigma').

Robustness and reaching time
----------------------------
With the model error Delta = f - f^ (filter lag of w'^, torque noise, parameter errors,
actuator lag), the closed loop is s' = Delta - k sat(s / phi). If |Delta| <= Delta_max <
k, then outside the boundary layer d|s|/dt <= -(k - Delta_max), so s enters |s| <= phi
within

.. math::

    t_{reach} \le \frac{|s(0)| - \phi}{k - \Delta_{max}},

and stays there; the switching gain k is chosen to dominate the model error. Inside the
layer (k_i = 0) the loop is s' = Delta - (k / phi) s: an offset phi Delta / k, which the
integrator removes for a constant Delta. k / phi is the loop bandwidth, bounded by the
actuator lag and by the step dt (k dt / phi < 1); see docs/controller.md for the values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

MAX_REACHING_GAIN = 1.0e4
MAX_INTEGRAL_GAIN = 1.0e3


@dataclass(frozen=True)
class SlidingModeGains:
    """Gains of the sliding mode slip law.

    Parameters
    ----------
    reaching_gain : float
        k of the reaching law s' = -k sat(s / phi), 1/s, in (0, 1e4]: the slip rate
        commanded outside the boundary layer; it must exceed the model error |Delta|.
    boundary_layer : float
        phi, width of the boundary layer in slip, in (0, 0.5]; inside it the switching
        term is linear with gain k / phi (1/s), which keeps the command smooth.
    integral_gain : float
        k_i of the conditional integrator, 1/s, in [0, 1e3]; 0 disables it.
    """

    reaching_gain: float
    boundary_layer: float
    integral_gain: float = 0.0

    def __post_init__(self) -> None:
        _check("SlidingModeGains", "reaching_gain", self.reaching_gain, 0.0, MAX_REACHING_GAIN, "in (0, 1e4] 1/s")
        _check("SlidingModeGains", "boundary_layer", self.boundary_layer, 0.0, 0.5, "in (0, 0.5]")
        value = self.integral_gain
        if not (_is_real(value) and 0.0 <= value <= MAX_INTEGRAL_GAIN):
            raise ValueError(f"SlidingModeGains.integral_gain must be a finite number in [0, 1e3] 1/s, got {value!r}")

    @property
    def bandwidth(self) -> float:
        """Linear gain k / phi of the switching term inside the boundary layer, 1/s."""
        return self.reaching_gain / self.boundary_layer


def _is_real(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _check(owner: str, name: str, value: object, low: float, high: float, allowed: str) -> None:
    """Raise unless ``low < value <= high``."""
    if not (_is_real(value) and low < value <= high):
        raise ValueError(f"{owner}.{name} must be a finite number {allowed}, got {value!r}")


@dataclass(frozen=True, slots=True)
class LawOutput:
    """One evaluation of the law.

    Attributes
    ----------
    torque : float
        Brake torque the law asks for, N m, before any limit (may be negative or above demand).
    sliding : float
        Sliding variable s, 1.
    integrator_rate : float
        sigma' at this step, 1 (the integrator advances by ``dt`` times it if allowed).
    """

    torque: float
    sliding: float
    integrator_rate: float


class SlidingModeLaw:
    """The slip law of one wheel, with its conditional-integrator state.

    Parameters
    ----------
    gains : SlidingModeGains
        k, phi, k_i.
    wheel_radius : float
        Rolling radius r of the controller's model, m, > 0.
    wheel_inertia : float
        Wheel inertia J of the controller's model, kg m^2, > 0.
    """

    def __init__(self, gains: SlidingModeGains, wheel_radius: float, wheel_inertia: float) -> None:
        if not (_is_real(wheel_radius) and wheel_radius > 0.0):
            raise ValueError(f"SlidingModeLaw.wheel_radius must be a finite number > 0 m, got {wheel_radius!r}")
        if not (_is_real(wheel_inertia) and wheel_inertia > 0.0):
            raise ValueError(f"SlidingModeLaw.wheel_inertia must be a finite number > 0 kg m^2, got {wheel_inertia!r}")
        self.gains = gains
        self._r = float(wheel_radius)
        self._j = float(wheel_inertia)
        self._sigma = 0.0

    @property
    def integrator(self) -> float:
        """Conditional-integrator state sigma, slip s."""
        return self._sigma

    def reset(self) -> None:
        """Clear the integrator (after a loss of data or a new run)."""
        self._sigma = 0.0

    def evaluate(
        self, slip: float, speed: float, setpoint: float, tire_torque: float, deceleration: float
    ) -> LawOutput:
        """Brake torque for the current state; does not change the integrator.

        Parameters
        ----------
        slip : float
            Measured slip lambda, 1.
        speed : float
            Measured ground speed v, m/s, > 0.
        setpoint : float
            Slip set point lambda_ref, 1.
        tire_torque : float
            Estimated tire torque r F^_x = r mu^ F_z, N m.
        deceleration : float
            Estimated acceleration v'^ of the aircraft, m/s^2 (negative while braking).

        Returns
        -------
        LawOutput
            Unlimited torque, sliding variable, integrator rate.
        """
        g = self.gains
        ki, phi = g.integral_gain, g.boundary_layer
        s = (slip - setpoint) + ki * self._sigma
        sat = s / phi
        if sat > 1.0:
            sat = 1.0
        elif sat < -1.0:
            sat = -1.0
        sigma_rate = -ki * self._sigma + phi * sat
        equivalent = tire_torque - (self._j / self._r) * (1.0 - slip) * deceleration
        torque = equivalent - (self._j * speed / self._r) * (g.reaching_gain * sat + ki * sigma_rate)
        return LawOutput(torque, s, sigma_rate)

    def advance(self, output: LawOutput, dt: float) -> None:
        """Integrate sigma over ``dt`` s with the rate of ``output`` (skip it while the command is limited)."""
        self._sigma += dt * output.integrator_rate
