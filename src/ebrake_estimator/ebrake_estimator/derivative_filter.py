"""Filtered differentiator D(s) = s / (tau s + 1)^2 with its matching low-pass L(s) = 1 / (tau s + 1)^2.

One second-order, critically damped state-space filter gives both outputs:
the state is (y, y') with y = L[u], so y' = s L[u] = D[u]. Using the pair of
outputs of the same filter is what lets the reconstruction low-pass every
signal with exactly the lag of the derivative (see ``reconstruction.py``).

The filter is discretized exactly for an input that is linear between
samples (first-order hold), for any step length, so a sample period that
varies or a skipped sample needs no re-tuning and the derivative of a ramp is
exact with no half-sample delay. Streaming (:class:`FilteredDifferentiator`)
and batch (:func:`filter_batch`) forms run the same arithmetic and agree to
the last bit.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike


def _advance(y: float, yd: float, u0: float, u1: float, h: float, tau: float) -> tuple[float, float]:
    """Exact state after ``h`` seconds of an input ramping linearly from ``u0`` to ``u1``.

    For a ramp of slope m the steady state is y = u - 2 tau m, y' = m; the
    deviation from it decays with the closed-form transition matrix of the
    double pole at -1/tau: exp(-h/tau) [[1 + h/tau, h], [-h/tau^2, 1 - h/tau]].
    """
    m = (u1 - u0) / h
    e0 = y - (u0 - 2.0 * tau * m)
    e1 = yd - m
    a = h / tau
    decay = math.exp(-a)
    f0 = decay * ((1.0 + a) * e0 + h * e1)
    f1 = decay * (-(a / tau) * e0 + (1.0 - a) * e1)
    return u1 - 2.0 * tau * m + f0, m + f1


def _check_tau(tau: float) -> None:
    if not math.isfinite(tau) or tau <= 0.0:
        raise ValueError(f"time constant tau must be a finite number > 0 s, got {tau!r}")


class FilteredDifferentiator:
    """Streaming filter for one signal: low-passed value L[u] and derivative D[u].

    Parameters
    ----------
    tau : float
        Time constant of the double pole, s, > 0. The low-pass output lags a
        ramp by 2 tau; the derivative output lags a change of slope by 2 tau.

    Notes
    -----
    The filter starts at rest on its first sample (value = sample, derivative
    = 0); the start-up error decays as exp(-t/tau) (1 + t/tau), so a consumer
    should ignore the outputs for several tau (about 1e-3 of the initial
    slope error remains after 10 tau).
    """

    __slots__ = ("_tau", "_u", "_y", "_yd", "_started")

    def __init__(self, tau: float) -> None:
        _check_tau(tau)
        self._tau = float(tau)
        self._u = 0.0
        self._y = 0.0
        self._yd = 0.0
        self._started = False

    @property
    def tau(self) -> float:
        """Time constant, s."""
        return self._tau

    @property
    def sample(self) -> float:
        """Last input sample u, unfiltered."""
        return self._u

    @property
    def value(self) -> float:
        """Low-passed signal L[u], in the unit of u."""
        return self._y

    @property
    def derivative(self) -> float:
        """Filtered derivative D[u], in the unit of u per second."""
        return self._yd

    def reset(self, u: float) -> None:
        """Restart at rest on sample ``u``: value ``u``, derivative 0."""
        self._u = float(u)
        self._y = float(u)
        self._yd = 0.0
        self._started = True

    def step(self, u: float, dt: float) -> None:
        """Advance by ``dt`` seconds (> 0) to the new sample ``u``; the first call after construction resets.

        Parameters
        ----------
        u : float
            New sample, finite.
        dt : float
            Time since the previous sample, s, > 0 (ignored on the first sample).
        """
        if not self._started:
            self.reset(u)
            return
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0 s, got {dt!r}")
        self._y, self._yd = _advance(self._y, self._yd, self._u, float(u), float(dt), self._tau)
        self._u = float(u)


def filter_batch(t: ArrayLike, u: ArrayLike, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """Low-passed value and filtered derivative of a sampled signal, started at rest on ``u[0]``.

    Same arithmetic as feeding :class:`FilteredDifferentiator` sample by
    sample, so the two agree exactly.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times, s, finite and strictly increasing (any spacing).
    u : array_like, shape (N,)
        Samples, finite.
    tau : float
        Time constant, s, > 0.

    Returns
    -------
    value, derivative : np.ndarray, shape (N,)
        L[u] in the unit of u and D[u] in the unit of u per second.
    """
    _check_tau(tau)
    t_arr = np.asarray(t, dtype=float)
    u_arr = np.asarray(u, dtype=float)
    if t_arr.ndim != 1 or t_arr.shape != u_arr.shape:
        raise ValueError(f"t and u must be 1-D of the same length, got shapes {t_arr.shape} and {u_arr.shape}")
    value = np.empty_like(u_arr)
    derivative = np.empty_like(u_arr)
    if u_arr.size == 0:
        return value, derivative
    if not (np.all(np.isfinite(t_arr)) and np.all(np.isfinite(u_arr))):
        raise ValueError("t and u must be finite")
    steps = np.diff(t_arr)
    if np.any(steps <= 0.0):
        raise ValueError("t must be strictly increasing")
    # Plain floats: numpy scalar arithmetic is slower and must not differ from the streaming form.
    times = t_arr.tolist()
    samples = u_arr.tolist()
    y, yd = samples[0], 0.0
    value[0], derivative[0] = y, yd
    for k in range(1, len(samples)):
        y, yd = _advance(y, yd, samples[k - 1], samples[k], times[k] - times[k - 1], tau)
        value[k] = y
        derivative[k] = yd
    return value, derivative
