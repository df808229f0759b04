r"""The least-squares slope of y on x with a linear drift in u, and its significance.

Both the controller's ``probe`` (tire torque against slip, drift in time) and the estimator's tire
evidence (friction against slip, drift in time) fit

.. math::

    y = c_0 + c_1 u + g x

and act only on a slope beyond a number of standard errors. This is that fit, from centred sums
(the intercept drops out and leaves two normal equations in c_1 and g).
"""

from __future__ import annotations

import math


def slope_and_z(
    n: float, s_uu: float, s_ux: float, s_xx: float, s_uy: float, s_xy: float, s_yy: float
) -> tuple[float, float] | None:
    """Slope g of y on x and g over its standard error, from centred sums; None when u and x are collinear.

    Parameters
    ----------
    n : float
        Number of samples, > 3 (three coefficients are fitted).
    s_uu, s_ux, s_xx, s_uy, s_xy, s_yy : float
        Centred sums of products, e.g. ``s_ux`` = sum (u - mean u)(x - mean x).

    Returns
    -------
    (g, z) or None
        z is +-inf when the residual vanishes.
    """
    det = s_uu * s_xx - s_ux * s_ux
    if not det > 0.0:
        return None
    g = (s_uu * s_xy - s_ux * s_uy) / det
    c1 = (s_xx * s_uy - s_ux * s_xy) / det
    residual = max(s_yy - c1 * s_uy - g * s_xy, 0.0) / (n - 3)
    var_g = residual * s_uu / det
    return g, g / math.sqrt(var_g) if var_g > 0.0 else math.copysign(math.inf, g)
