"""Dryden turbulence: the first-order process against the MIL-F-8785C spectra it stands for."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from uavmrta.sim.dynamics import GaussMarkov, GustParams, GustWind

FEET = 0.3048


def _autocorrelation(series: np.ndarray, lags: list[int]) -> np.ndarray:
    # series (steps, processes): the sample autocorrelation at each lag, pooled over processes.
    x = series - series.mean(axis=0)
    var = np.mean(x * x)
    return np.array([np.mean(x[: len(x) - k] * x[k:]) / var for k in lags])


def test_gauss_markov_has_the_dryden_variance_and_time_scale():
    # 64 processes x 20000 steps of 0.1 s with tau = 2 s: about 32000 independent samples, so
    # the variance is known to about 1 % and the autocorrelation to about 0.01 (fixed seed).
    sigma, tau, dt = 1.5, 2.0, 0.1
    process = GaussMarkov((64,), sigma, tau, np.random.default_rng(7))
    series = np.array([process.update(dt).copy() for _ in range(20000)])
    assert series.std() == pytest.approx(sigma, rel=0.03)
    lags = [1, round(tau / dt), round(2 * tau / dt)]
    np.testing.assert_allclose(
        _autocorrelation(series, lags), np.exp(-np.array(lags) * dt / tau), atol=0.02
    )
    # The integral time scale, the area under the autocorrelation, is tau.
    rho = _autocorrelation(series, list(range(0, round(6 * tau / dt))))
    assert np.sum(rho) * dt - dt / 2 == pytest.approx(tau, rel=0.08)


def _dryden_integral_scale(length_m: float, lateral: bool) -> float:
    # The integral scale (area under the normalised autocorrelation) of MIL-F-8785C's Dryden
    # spectra, from the spectrum itself: pi / 2 * Phi(0) / sigma^2 with Phi one-sided in Omega.
    def phi(omega: float) -> float:
        x = (length_m * omega) ** 2
        if lateral:
            return length_m / math.pi * (1 + 3 * x) / (1 + x) ** 2
        return 2 * length_m / math.pi / (1 + x)

    variance, _ = integrate.quad(phi, 0.0, math.inf)
    assert variance == pytest.approx(1.0, rel=1e-6)  # the spectra's normalisation
    return math.pi / 2 * phi(0.0)


@pytest.mark.parametrize("altitude_m", [5.0, 20.0, 100.0])
def test_low_altitude_time_constants_match_the_spectra(altitude_m):
    v = 6.0
    gusts = GustParams.dryden_low_altitude(8.0, altitude_m, airspeed_m_s=v)
    h_ft = altitude_m / FEET
    base = 0.177 + 0.000823 * h_ft
    l_u = h_ft / base**1.2 * FEET
    assert gusts.time_constant_s[0] * v == pytest.approx(_dryden_integral_scale(l_u, False))
    assert gusts.time_constant_s[2] * v == pytest.approx(_dryden_integral_scale(altitude_m, True))
    assert gusts.sigma_m_s[2] == pytest.approx(0.8)  # sigma_w = 0.1 W20
    assert gusts.sigma_m_s[0] == pytest.approx(0.8 / base**0.4)


def test_steady_wind_flies_the_dryden_turbulence_at_the_flight_level():
    wind = GustParams.steady(6.0, 90.0, altitude_m=20.0, cruise_speed_m_s=5.0)
    np.testing.assert_allclose(wind.mean_wind_enu_m_s, [-6.0, 0.0, 0.0], atol=1e-12)
    dryden = GustParams.dryden_low_altitude(6.0, 20.0, airspeed_m_s=math.hypot(6.0, 5.0))
    assert wind.sigma_m_s == dryden.sigma_m_s
    assert wind.time_constant_s == dryden.time_constant_s
    calm_gusts = GustParams.steady(6.0, 90.0, turbulence="none")
    assert calm_gusts.sigma_m_s == (0.0, 0.0, 0.0)
    severe = GustParams.steady(6.0, 90.0, altitude_m=20.0, turbulence="severe")
    assert severe.sigma_m_s[2] == pytest.approx(0.1 * 45 * 1852 / 3600)  # 45 kt W20
    with pytest.raises(ValueError, match="turbulence"):
        GustParams.steady(6.0, 90.0, turbulence="gale")  # type: ignore[arg-type]


def test_for_mission_takes_the_lowest_altitude_and_mean_cruise(laugui):
    wind = GustParams.for_mission(laugui, 5.0, 0.0)
    altitude = laugui.georef.flight_altitude
    assert wind == GustParams.steady(5.0, 0.0, altitude_m=altitude, cruise_speed_m_s=5.0)


def test_gust_wind_is_deterministic_with_the_seed():
    params = GustParams.steady(6.0, 45.0, altitude_m=15.0)

    def series(seed: int) -> np.ndarray:
        wind = GustWind(3, params, np.random.default_rng(seed))
        return np.array([wind.update(0.02) for _ in range(200)])

    assert np.array_equal(series(4), series(4))
    assert not np.array_equal(series(4), series(5))
