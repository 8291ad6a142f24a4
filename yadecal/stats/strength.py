"""Strength envelopes fitted to peak stresses (pure functions, SI units).

- Mohr–Coulomb from triaxial peaks: sigma1 = UCS + q sigma3, q = (1 + sin phi)/(1 - sin phi),
  cohesion c = UCS / (2 sqrt q).
- Mohr–Coulomb from direct shear: tau = c + sigma_n tan phi.
- Consistency of a UCS with an envelope fitted at higher confinement: a rock's strength can only
  rise with confinement, so UCS <= sigma1(sigma3_low) on that envelope (``confinement_gain``,
  ``closest_monotone``); and what a straight envelope from sigma3 = 0 can match of UCS, c and
  phi together (``closest_straight``).
- Hoek–Brown (intact rock, s = 1, a = 0.5): sigma1 = sigma3 + sigma_c sqrt(m_i sigma3/sigma_c + 1).
- Mogi (1967), 003_da92f10f9c887c06.txt Eq. 3: (sigma1 - sigma3)/2 = f[(sigma1 + beta sigma2 + sigma3)/2],
  f parabolic (A x^2 + B x + C); beta chosen to minimise the misfit.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize, minimize_scalar


def mohr_coulomb_triaxial(sigma3, sigma1) -> dict:
    """Least-squares line sigma1 = a + q sigma3 through the peaks."""
    s3, s1 = np.asarray(sigma3, float), np.asarray(sigma1, float)
    if len(s3) < 2 or np.ptp(s3) <= 0:
        raise ValueError("a Mohr–Coulomb fit needs peaks at two or more confining pressures")
    q, a = np.polyfit(s3, s1, 1)
    q = max(q, 1.0 + 1e-12)
    sin_phi = (q - 1.0) / (q + 1.0)
    return {"friction_angle": math.degrees(math.asin(sin_phi)), "cohesion": a / (2.0 * math.sqrt(q)),
            "intercept_ucs": a, "slope_q": q}


def mohr_coulomb_sigma1(cohesion: float, friction_angle: float, sigma3: float) -> float:
    """sigma1 at failure on the Mohr–Coulomb line: 2 c sqrt(q) + q sigma3 (friction angle in deg)."""
    s = math.sin(math.radians(friction_angle))
    q = (1.0 + s) / (1.0 - s)
    return 2.0 * cohesion * math.sqrt(q) + q * sigma3


def confinement_gain(ucs: float, cohesion: float, friction_angle: float, sigma3_low: float) -> float:
    """sigma1 at the lowest confinement of an envelope fitted over [sigma3_low, ...], over the
    UCS.  Below 1 the UCS lies above that envelope, which no strength rising with confinement
    can do (the Shuichang granite: 0.83); the bonded-particle models tried on it give 1.4-4.6."""
    return mohr_coulomb_sigma1(cohesion, friction_angle, sigma3_low) / ucs


def closest_monotone(ucs: float, cohesion: float, friction_angle: float, sigma3_low: float) -> dict:
    """The (UCS, c, phi) nearest in relative terms (least squares of the three relative changes)
    to the given ones with UCS <= sigma1(sigma3_low): what the best model whose strength rises
    with confinement can match of these three.  Already consistent -> no change."""
    if confinement_gain(ucs, cohesion, friction_angle, sigma3_low) >= 1.0:
        return {"ucs": ucs, "cohesion": cohesion, "friction_angle": friction_angle,
                "relative_changes": (0.0, 0.0, 0.0), "rms": 0.0}

    def at(x):
        return ucs * (1 + x[0]), cohesion * (1 + x[1]), friction_angle * (1 + x[2])

    def slack(x):                                      # >= 0: consistent (in units of the UCS)
        u, c, phi = at(x)
        return (mohr_coulomb_sigma1(c, phi, sigma3_low) - u) / ucs

    res = minimize(lambda x: float(np.dot(x, x)), np.zeros(3), method="SLSQP",
                   bounds=[(-0.9, 2.0), (-0.9, 2.0), (-0.9, min(2.0, 89.0 / max(friction_angle, 1e-3) - 1))],
                   constraints=[{"type": "ineq", "fun": slack}])
    if not res.success or slack(res.x) < -1e-6:
        raise ValueError(f"no consistent (UCS, c, phi) found near {ucs:g}, {cohesion:g}, {friction_angle:g}: "
                         f"{res.message}")
    u, c, phi = (float(v) for v in at(res.x))
    return {"ucs": u, "cohesion": c, "friction_angle": phi, "relative_changes": tuple(float(v) for v in res.x),
            "rms": float(math.sqrt(np.dot(res.x, res.x) / 3))}


def closest_straight(ucs: float, cohesion: float, friction_angle: float) -> dict:
    """The (UCS, c, phi) nearest in relative terms (least squares of the three relative changes)
    to the given ones with the UCS on the envelope's own line, UCS = 2 c sqrt(q): what a model
    whose strength is one straight Mohr-Coulomb line from sigma3 = 0 through the triaxial range
    can match of these three.  The Shuichang granite (UCS 125.7 MPa on a line whose intercept is
    54.8 MPa) allows no better than UCS -32 %, c +18 %, phi +26 %."""
    def at(x):
        return ucs * (1 + x[0]), cohesion * (1 + x[1]), friction_angle * (1 + x[2])

    def on_line(x):                                    # = 0: the UCS on its own line (units of the UCS)
        u, c, phi = at(x)
        return (mohr_coulomb_sigma1(c, phi, 0.0) - u) / ucs

    res = minimize(lambda x: float(np.dot(x, x)), np.zeros(3), method="SLSQP",
                   bounds=[(-0.9, 2.0), (-0.9, 2.0), (-0.9, min(2.0, 89.0 / max(friction_angle, 1e-3) - 1))],
                   constraints=[{"type": "eq", "fun": on_line}])
    if not res.success or abs(on_line(res.x)) > 1e-6:
        raise ValueError(f"no straight envelope found near {ucs:g}, {cohesion:g}, {friction_angle:g}: {res.message}")
    u, c, phi = (float(v) for v in at(res.x))
    return {"ucs": u, "cohesion": c, "friction_angle": phi, "relative_changes": tuple(float(v) for v in res.x),
            "sum_of_squares": float(np.dot(res.x, res.x)), "rms": float(math.sqrt(np.dot(res.x, res.x) / 3))}


def mohr_coulomb_shear(normal_stress, shear_stress) -> dict:
    sn, tau = np.asarray(normal_stress, float), np.asarray(shear_stress, float)
    if len(sn) < 2 or np.ptp(sn) <= 0:
        raise ValueError("a shear envelope needs peaks at two or more normal stresses")
    tan_phi, c = np.polyfit(sn, tau, 1)
    return {"friction_angle": math.degrees(math.atan(max(tan_phi, 0.0))), "cohesion": c}


def hoek_brown(sigma3, sigma1, ucs: float | None = None) -> dict:
    """Fit m_i (and sigma_c unless given) of the intact Hoek–Brown criterion."""
    s3, s1 = np.asarray(sigma3, float), np.asarray(sigma1, float)
    y = (s1 - s3) ** 2                       # = sigma_c m sigma3 + sigma_c^2 : linear in sigma3
    if ucs is None:
        slope, icpt = np.polyfit(s3, y, 1)
        sc = math.sqrt(max(icpt, 1e-30))
    else:
        sc = ucs
        slope = float(np.sum((y - sc ** 2) * s3) / max(np.sum(s3 ** 2), 1e-30))
    return {"m_i": slope / sc, "sigma_c": sc}


def mogi(sigma1, sigma2, sigma3) -> dict:
    """Best-fit beta of Mogi's criterion with a parabolic f (003, Eq. 3)."""
    s1, s2, s3 = (np.asarray(v, float) for v in (sigma1, sigma2, sigma3))
    tau = 0.5 * (s1 - s3)

    def misfit(beta):
        x = 0.5 * (s1 + beta * s2 + s3)
        coef = np.polyfit(x, tau, 2)
        return float(np.sum((np.polyval(coef, x) - tau) ** 2))

    if len(s1) < 4:
        raise ValueError("a Mogi fit needs at least four peaks (a parabola and beta)")
    best = minimize_scalar(misfit, bounds=(0.0, 1.0), method="bounded")
    x = 0.5 * (s1 + best.x * s2 + s3)
    return {"beta": float(best.x), "coefficients": np.polyfit(x, tau, 2).tolist(), "sse": float(best.fun)}
