"""Student-t and F quantiles (model.student_t) against published table values."""

from __future__ import annotations

import math

import pytest

from uamflight.model.student_t import (
    rayleigh_quantile_95,
    t_cdf,
    t_quantile_975,
    welch_satterthwaite_dof,
)

# t_{0.975}(nu), e.g. NIST/SEMATECH e-Handbook table 1.3.6.7.2 (integer nu).
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 10: 2.228, 30: 2.042, 100: 1.984}
# F_{0.95}(2, nu): table 1.3.6.7.3.
F95_2 = {2: 19.000, 3: 9.552, 5: 5.786, 10: 4.103, 30: 3.316}


@pytest.mark.parametrize(("nu", "t"), sorted(T975.items()))
def test_the_t_quantile_is_the_tables(nu: int, t: float) -> None:
    assert t_quantile_975(nu) == pytest.approx(t, abs=6e-4)
    assert t_cdf(t_quantile_975(nu), nu) == pytest.approx(0.975, abs=1e-10)


def test_between_integers_and_at_infinity() -> None:
    assert T975[3] > t_quantile_975(3.5) > T975[4]
    assert t_quantile_975(math.inf) == pytest.approx(1.959964, abs=1e-6)
    assert t_cdf(0.0, 2.5) == pytest.approx(0.5)
    assert t_cdf(-1.0, 4.0) == pytest.approx(1.0 - t_cdf(1.0, 4.0))
    with pytest.raises(ValueError):
        t_quantile_975(0.0)


@pytest.mark.parametrize(("nu", "f"), sorted(F95_2.items()))
def test_the_level_quantile_is_that_of_f_2_nu(nu: int, f: float) -> None:
    assert rayleigh_quantile_95(nu) == pytest.approx(math.sqrt(2.0 * f), rel=2e-4)


def test_the_level_quantile_tends_to_rayleigh() -> None:
    assert rayleigh_quantile_95(math.inf) == pytest.approx(math.sqrt(-2.0 * math.log(0.05)))
    assert rayleigh_quantile_95(1e6) == pytest.approx(rayleigh_quantile_95(math.inf), rel=1e-5)


def test_welch_satterthwaite() -> None:
    assert welch_satterthwaite_dof(1.0, 0.0, 3.0) == math.inf
    assert welch_satterthwaite_dof(0.0, 1.0, 3.0) == pytest.approx(3.0)
    assert welch_satterthwaite_dof(1.0, 1.0, 3.0) == pytest.approx(12.0)  # half known: 4x the dof
