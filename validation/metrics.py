"""Error metrics: the normalised root-mean-square error of METHOD.md Eq. 22 and its reading.

Eq. 22: with x_i the reference values and xhat_i the candidate's on the same points,

    RMSE  = sqrt( mean_i (x_i - xhat_i)^2 )
    NRMSE = RMSE / mean_i(x_i)

The paper reads NRMSE < 10 % as accurate, 10-20 % good, 20-30 % fair and > 30 % poor (a value
on a boundary takes the worse reading: 10 % is good). Two points of our reading of Eq. 22:
points where either value is undefined (NaN: no material in a velocity band) are left out, and
the mean of the reference is taken in absolute value, so that the vertical velocity (negative,
downwards) gives a positive NRMSE with the same reading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

READINGS = ((0.10, "accurate"), (0.20, "good"), (0.30, "fair"))
WORST_READING = "poor"


def rmse(reference: np.ndarray, candidate: np.ndarray) -> float:
    """sqrt(mean((x - xhat)^2)) over the points where both are finite (Eq. 22)."""
    reference, candidate = _paired(reference, candidate)
    return float(np.sqrt(np.mean((reference - candidate) ** 2)))


def nrmse(reference: np.ndarray, candidate: np.ndarray) -> float:
    """RMSE / |mean(x)|, x the reference (Eq. 22); arrays of the same shape, any units.
    Raises ValueError when no point is defined in both or the reference's mean is zero."""
    reference, candidate = _paired(reference, candidate)
    mean = abs(float(np.mean(reference)))
    if mean == 0.0:
        raise ValueError("the reference's mean is zero: Eq. 22 is undefined")
    return float(np.sqrt(np.mean((reference - candidate) ** 2))) / mean


def _paired(reference: np.ndarray, candidate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    reference, candidate = np.asarray(reference, dtype=float), np.asarray(candidate, dtype=float)
    if reference.shape != candidate.shape:
        raise ValueError(f"reference {reference.shape} and candidate {candidate.shape} differ in shape")
    both = np.isfinite(reference) & np.isfinite(candidate)
    if not both.any():
        raise ValueError("no point is defined in both the reference and the candidate")
    return reference[both], candidate[both]


def reading(value: float) -> str:
    """The paper's reading of an NRMSE (a fraction, 0.1 = 10 %)."""
    if not math.isfinite(value):
        return "n/a"
    for bound, name in READINGS:
        if value < bound:
            return name
    return WORST_READING


def on_reference_points(reference_x: np.ndarray, candidate_x: np.ndarray, candidate: np.ndarray) -> np.ndarray:
    """The candidate's values at the reference's points (linear interpolation; NaN outside the
    candidate's range); the identity when the two share the points, as the campaign's do."""
    reference_x, candidate_x = np.asarray(reference_x, float), np.asarray(candidate_x, float)
    if reference_x.shape == candidate_x.shape and np.allclose(reference_x, candidate_x, rtol=0, atol=1e-12):
        return np.asarray(candidate, float)
    return np.interp(reference_x, candidate_x, candidate, left=np.nan, right=np.nan)


@dataclass(frozen=True)
class Score:
    """NRMSE of one observable at one time (s), at a level (m; NaN where none), over points."""

    observable: str
    time: float
    level: float
    nrmse: float
    points: int

    @property
    def reading(self) -> str:
        return reading(self.nrmse)


def score(observable: str, time: float, level: float, reference_x: np.ndarray, reference: np.ndarray,
          candidate_x: np.ndarray, candidate: np.ndarray) -> Score:
    """NRMSE of a profile against the reference's (Eq. 22) on the reference's points; NaN
    when Eq. 22 is undefined for them (no common point, zero mean)."""
    values = on_reference_points(reference_x, candidate_x, candidate)
    points = int(np.count_nonzero(np.isfinite(reference) & np.isfinite(values)))
    try:
        value = nrmse(reference, values)
    except ValueError:
        value = float("nan")
    return Score(observable=observable, time=float(time), level=float(level), nrmse=value, points=points)


def mean_nrmse(values: Sequence[float]) -> float:
    """Mean of per-time NRMSE values (the paper's "on average over the four times"); NaN if any
    is undefined, so that a missing time is never averaged away."""
    values = np.asarray(list(values), dtype=float)
    return float(np.mean(values)) if values.size else float("nan")


def relative_error(reference: float, candidate: float) -> float:
    """|candidate - reference| / |reference| (for scalars such as the steady rate)."""
    return abs(candidate - reference) / abs(reference) if reference != 0 else float("nan")


def convergence_order(spacing: Sequence[float], error: Sequence[float]) -> float:
    """Slope p of the least-squares line through (log l0, log error): error ~ C l0^p. Needs at
    least two settings with finite positive errors, else NaN."""
    spacing, error = np.asarray(spacing, float), np.asarray(error, float)
    usable = np.isfinite(error) & (error > 0) & np.isfinite(spacing) & (spacing > 0)
    if np.unique(spacing[usable]).size < 2:
        return float("nan")
    slope, _ = np.polyfit(np.log(spacing[usable]), np.log(error[usable]), 1)
    return float(slope)


def observed_order(spacing: Sequence[float], value: Sequence[float]) -> float:
    """Observed order of convergence p of a quantity Q computed at three spacings, from
    Q(h) = Q0 + C h^p (Richardson extrapolation, as in Roache 1998, Verification and Validation in
    Computational Science and Engineering): the root p of

        (Q1 - Q2) / (Q2 - Q3) = (h1^p - h2^p) / (h2^p - h3^p),     h1 > h2 > h3,

    which for a constant ratio r = h1/h2 = h2/h3 is p = log((Q1 - Q2)/(Q2 - Q3)) / log r. Unlike
    an error against DEM, this measures how fast the solution itself settles with l0. NaN when
    the differences change sign (not in the asymptotic range) or no p in (0.05, 10) fits."""
    from scipy.optimize import brentq

    order = np.argsort(np.asarray(spacing, float))[::-1]
    h = np.asarray(spacing, float)[order]
    q = np.asarray(value, float)[order]
    if h.size != 3 or not (np.all(np.isfinite(q)) and h[0] > h[1] > h[2] > 0):
        return float("nan")
    ratio = (q[0] - q[1]) / (q[1] - q[2]) if q[1] != q[2] else math.inf
    if not math.isfinite(ratio) or ratio <= 0:
        return float("nan")

    def mismatch(p: float) -> float:
        return (h[0] ** p - h[1] ** p) / (h[1] ** p - h[2] ** p) - ratio

    low, high = 0.05, 10.0
    if mismatch(low) * mismatch(high) > 0:
        return float("nan")
    return float(brentq(mismatch, low, high))
