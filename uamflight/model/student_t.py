"""Student-t and F quantiles for intervals whose variance is itself estimated (pure stdlib).

The plane's interval (model.plane_uncertainty) adds a known variance (the configured error sources) to
one estimated from few residuals (the roof's roughness, pooled with its prior): its quantile is that of
a Student t with the Welch-Satterthwaite degrees of freedom instead of the normal's 1.96, so that an
interval built on one or two residual degrees of freedom is as wide as what it knows allows.
"""

from __future__ import annotations

import math

_EPS = 1e-14
_MAX_ITER = 300
NORMAL_975 = 1.959963984540054  # two-sided 95 %: the t quantile as its degrees of freedom grow


def _beta_cf(a: float, b: float, x: float) -> float:
    """The continued fraction of the incomplete beta function (modified Lentz)."""
    tiny = 1e-300
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, _MAX_ITER):
        m2 = 2 * m
        for num in (
            m * (b - m) * x / ((a + m2 - 1.0) * (a + m2)),
            -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0)),
        ):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + num / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < _EPS:
            break
    return h


def regularized_beta(a: float, b: float, x: float) -> float:
    """I_x(a, b) for a, b > 0 and 0 <= x <= 1."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    ln_front = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(ln_front) * _beta_cf(a, b, x) / a
    return 1.0 - math.exp(ln_front) * _beta_cf(b, a, 1.0 - x) / b


def t_cdf(t: float, nu: float) -> float:
    """P(T <= t) for Student's t with nu > 0 degrees of freedom (nu = inf: the normal)."""
    if math.isinf(nu):
        return 0.5 * math.erfc(-t / math.sqrt(2.0))
    tail = 0.5 * regularized_beta(0.5 * nu, 0.5, nu / (nu + t * t))
    return 1.0 - tail if t >= 0.0 else tail


def t_quantile_975(nu: float) -> float:
    """The two-sided 95 % quantile of Student's t with nu degrees of freedom (nu > 0, inf allowed)."""
    if nu <= 0.0:
        raise ValueError(f"degrees of freedom must be positive, got {nu}")
    if math.isinf(nu) or nu > 1e7:
        return NORMAL_975
    lo, hi = NORMAL_975, 13.0  # t_975(1) = 12.71
    while t_cdf(hi, nu) < 0.975:
        lo, hi = hi, 2.0 * hi
    for _ in range(100):  # bisection: the CDF is monotone; 100 halvings reach double precision
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, nu) < 0.975:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12 * hi:
            break
    return 0.5 * (lo + hi)


def rayleigh_quantile_95(nu: float) -> float:
    """The 95 % quantile of |g| / sigma for an isotropic 2-D normal g whose sigma^2 is estimated on nu
    degrees of freedom: |g|^2 / (2 s^2) is F(2, nu), whose quantile is closed-form. nu = inf: Rayleigh."""
    if nu <= 0.0:
        raise ValueError(f"degrees of freedom must be positive, got {nu}")
    if math.isinf(nu) or nu > 1e7:
        return math.sqrt(-2.0 * math.log(0.05))
    f95 = 0.5 * nu * (0.05 ** (-2.0 / nu) - 1.0)
    return math.sqrt(2.0 * f95)


def welch_satterthwaite_dof(var_known: float, var_estimated: float, nu_estimated: float) -> float:
    """The degrees of freedom of var_known + var_estimated, the known part on infinitely many."""
    if var_estimated <= 0.0:
        return math.inf
    total = var_known + var_estimated
    return total * total * nu_estimated / (var_estimated * var_estimated)
