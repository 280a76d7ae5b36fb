"""How the MPS operators' errors scale with l0 on a disordered particle set (issue 11).

Each operator of the solver is applied, on a given particle set, to a smooth analytic field, a
plane wave of wavelength lambda_w (m),

    f = sin(phase),  u = (sin(phase), cos(phase)),  phase = k.x + c,  k = (2 pi / lambda_w) (cos a, sin a)

(eight waves: four directions a, two phases c; WAVES), and its result is compared with the exact
derivative at the particles whose kernel supports lie inside the set (``evaluated_rows``).
Refining l0 at a fixed particle arrangement is the same as lengthening lambda_w at a fixed l0,
so the error e(l0 / lambda_w) at successive wavelengths (the test: 32, 64, 128 l0) gives the
observed order p, e ~ (l0 / lambda_w)^p: p = log2(e(lambda_w) / e(2 lambda_w)).

What Taylor expansion about particle i predicts (r_ij = x_j - x_i, W_ij the kernel, d = 2):
- On the square lattice every odd moment sum_j r_ij (...) W_ij vanishes, so every operator is
  second order.
- On a disordered set (jittered by a fixed fraction of l0, or a snapshot of a flow):
  - Eq. 5's gradient, Eq. 6's divergence and Eq. 15's strain rate return (d/n0) M_i grad f with
    M_i = sum_j r_ij r_ij^T W_ij / r_ij^2 != (n0/d) I: a relative error that does not fall with
    l0 (order 0).
  - The pressure gradient's p_min shift adds (p_i - p_min,i)(d/n0) sum_j r_ij W_ij / r_ij^2:
    p_i - p_min,i ~ re |grad p| and the sum ~ (disorder) / l0, again order 0, whether or not
    M_i^-1 replaces d/n0 (the scene option "corrected" only changes the normalisation).
  - The corrected strain rate (M_i^-1) is exact for linear fields; what is left is the
    Hessian's odd moment, O(l0 / lambda_w): order 1.
  - Eq. 7's Laplacian and Eq. 18's viscous term, 2d/(lambda n0) sum_j (f_j - f_i) W_ij, keep the
    first-order term grad f . sum_j r_ij W_ij ~ (disorder) l0 |grad f|, divided by lambda n0 ~
    l0^2: an error (lambda_w / l0) times the Laplacian's own size, order -1 (it grows as l0 falls).
  - The stress form's hourglass term (``wcmps.stress_divergence``, Eq. SD3) is Eq. 18 applied to
    the pair mismatch, which has the same first-order part: order -1.

All fields here are dimensionless (f of order 1); errors are relative RMS errors over the
evaluated particles and over eight waves (four directions, two phases; WAVES):
sqrt(sum |op - exact|^2 / sum |exact|^2).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from wcmps import neighbours, operators
from wcmps import stress_divergence
from wcmps.kernel import lattice_constants
from wcmps.kernel import weight as kernel_weight
from wcmps.particles import FLUID

DIMENSION = 2
WAVE_ANGLE = 0.4  # rad: the wave is not aligned with the lattice's axes
WAVE_PHASE = 0.3
# The operators measured, in the order of the tables: name -> what the solver calls it.
OPERATORS = {
    "gradient": "Eq. 5",
    "pressure_gradient": "Eq. 5 with p_min (the solver's pressure term)",
    "corrected_pressure_gradient": "the same, normalised by M^-1 (pressure_gradient_operator = corrected)",
    "divergence": "Eq. 6",
    "strain_rate": "Eq. 15",
    "corrected_strain_rate": "Eq. 15 with M^-1 (strain_rate_operator = corrected)",
    "laplacian": "Eq. 7",
    "viscous_laplacian": "Eqs. 17-18 at constant viscosity",
    "viscous_stress": "the stress form with its hourglass term (viscous_form = stress)",
    "viscous_stress_corrected": "the stress form with the corrected strain rate",
}


def plane_wave(position: np.ndarray, wavelength: float, angle: float = WAVE_ANGLE, offset: float = WAVE_PHASE) -> dict:
    """The analytic fields and their exact derivatives at position (N, 2) m, for a wave of
    wavelength (m) travelling at ``angle`` (rad) to x with phase ``offset`` (rad) at the origin:
    f (N,), grad f (N, 2) 1/m, lap f (N,) 1/m^2, u (N, 2), div u (N,) 1/m, E (N, 3: xx, yy, xy)
    1/s per m/s, lap u (N, 2) 1/m^2."""
    k = 2.0 * math.pi / wavelength
    kx, ky = k * math.cos(angle), k * math.sin(angle)
    phase = kx * position[:, 0] + ky * position[:, 1] + offset
    sin, cos = np.sin(phase), np.cos(phase)
    return {
        "f": sin,
        "grad_f": np.column_stack([kx * cos, ky * cos]),
        "lap_f": -k * k * sin,
        "u": np.column_stack([sin, cos]),
        "div_u": kx * cos - ky * sin,
        # u_x = sin: d/dx = kx cos, d/dy = ky cos; u_y = cos: d/dx = -kx sin, d/dy = -ky sin
        "strain_rate": np.column_stack([kx * cos, -ky * sin, 0.5 * (ky * cos - kx * sin)]),
        "lap_u": -k * k * np.column_stack([sin, cos]),
    }


# The waves averaged over: four directions (none along a lattice axis or diagonal) and two phases
# a quarter period apart, so that no particle sits at a node of every wave, and the error of a
# biased arrangement (a moment matrix that is not isotropic) is seen whatever its axes.
WAVES = tuple((WAVE_ANGLE + quarter * math.pi / 4.0, WAVE_PHASE + shift * math.pi / 2.0)
              for quarter in range(4) for shift in range(2))


class OperatorSet:
    """The solver's operators on one fluid particle set (no boundary particles): the neighbour
    list and the stress form's geometry are built once (they depend on the positions only)."""

    def __init__(self, position: np.ndarray, l0: float, re_over_l0: float):
        self.position = np.ascontiguousarray(position, dtype=float)
        self.re = re_over_l0 * l0
        constants = lattice_constants(l0, self.re, DIMENSION)
        self.n0, self.lam = constants.n0, constants.laplacian_lambda
        n = self.position.shape[0]
        self.list = neighbours.build(self.position, self.re)
        self.fluid, self.frame, self.stick = np.ones(n, dtype=bool), np.zeros((n, 5)), np.ones((n, 2))
        self.viscosity = np.ones(n)  # Pa s: at a constant viscosity every viscous form is mu lap u
        self.shapes = {corrected: stress_divergence.geometry(
            self.position, self.viscosity, self.fluid, self.frame, self.stick, 1.0, self.list.offsets,
            self.list.neighbours, self.re, self.n0, self.lam, DIMENSION, 0, corrected) for corrected in (False, True)}

    def results(self, wave: dict) -> dict:
        """Every operator of OPERATORS applied to a ``plane_wave``: name -> (result, exact)."""
        position, offsets, neighbour = self.position, self.list.offsets, self.list.neighbours
        re, n0, lam = self.re, self.n0, self.lam
        n = position.shape[0]
        results = {}
        out = np.zeros((n, 2))
        operators.gradient(position, wave["f"], offsets, neighbour, re, n0, DIMENSION, 0, n, out)
        results["gradient"] = (out.copy(), wave["grad_f"])
        for name, corrected in (("pressure_gradient", False), ("corrected_pressure_gradient", True)):
            operators.pressure_gradient(position, wave["f"], offsets, neighbour, re, n0, DIMENSION, 0, n, out, 0.0,
                                        corrected)
            results[name] = (out.copy(), wave["grad_f"])
        scalar = np.zeros(n)
        operators.divergence(position, wave["u"], offsets, neighbour, re, n0, DIMENSION, 0, n, scalar)
        results["divergence"] = (scalar.copy(), wave["div_u"])
        tensor, magnitude = np.zeros((n, 3)), np.zeros(n)
        for name, corrected in (("strain_rate", False), ("corrected_strain_rate", True)):
            operators.strain_rate(position, wave["u"], self.fluid, self.frame, self.stick, 1.0, offsets, neighbour, re,
                                  n0, DIMENSION, 0, n, tensor, magnitude, 0.0, corrected)
            results[name] = (tensor.copy(), wave["strain_rate"])
        operators.laplacian(position, wave["f"], offsets, neighbour, re, n0, lam, DIMENSION, 0, n, scalar)
        results["laplacian"] = (scalar.copy(), wave["lap_f"])
        operators.viscous_force(position, wave["u"], self.viscosity, self.fluid, self.frame, self.stick, 1.0, offsets,
                                neighbour, re, n0, lam, DIMENSION, 0, n, True, out)
        results["viscous_laplacian"] = (out.copy(), wave["lap_u"])
        for name, corrected in (("viscous_stress", False), ("viscous_stress_corrected", True)):
            results[name] = (stress_divergence.force(wave["u"], self.viscosity, self.shapes[corrected], 0), wave["lap_u"])
        return results

    def errors(self, wavelength: float, rows: np.ndarray) -> dict:
        """name -> the relative RMS error over ``rows`` and over the WAVES of this wavelength (m):
        sqrt(sum |op - exact|^2 / sum |exact|^2)."""
        squared = dict.fromkeys(OPERATORS, 0.0)
        exact_squared = dict.fromkeys(OPERATORS, 0.0)
        for angle, offset in WAVES:
            results = self.results(plane_wave(self.position, wavelength, angle, offset))
            for name in OPERATORS:
                value, exact = results[name]
                squared[name] += float(np.sum((value - exact)[rows] ** 2))
                exact_squared[name] += float(np.sum(exact[rows] ** 2))
        return {name: math.sqrt(squared[name] / exact_squared[name]) for name in OPERATORS}


def inside(position: np.ndarray, margin: float) -> np.ndarray:
    """The rows of position (N, 2) m at least ``margin`` m inside the set's bounding box: where
    an operator sees a whole kernel support."""
    low, high = position.min(axis=0), position.max(axis=0)
    return np.flatnonzero(np.all((position > low + margin) & (position < high - margin), axis=1))


def evaluated_rows(position: np.ndarray, l0: float, re_over_l0: float) -> np.ndarray:
    """The particles more than 2 re + l0 inside the set: the stress form is a two-pass
    operator (the gradients of the neighbours j, each with its own kernel support), so its value
    at i is free of the set's edge only there."""
    return inside(position, (2.0 * re_over_l0 + 1.0) * l0)


def error_table(position: np.ndarray, l0: float, re_over_l0: float, wavelengths_l0=(16, 32, 64),
                rows: np.ndarray | None = None) -> pd.DataFrame:
    """Relative RMS errors (OPERATORS' columns; ``OperatorSet.errors``) at each wavelength (index:
    lambda_w / l0), over ``rows`` (default: ``evaluated_rows``)."""
    if rows is None:
        rows = evaluated_rows(position, l0, re_over_l0)
    operator_set = OperatorSet(position, l0, re_over_l0)
    table = {wavelength: operator_set.errors(wavelength * l0, rows) for wavelength in wavelengths_l0}
    frame = pd.DataFrame.from_dict(table, orient="index")
    frame.index.name = "wavelength_over_l0"
    return frame


def observed_orders(errors: pd.DataFrame) -> pd.DataFrame:
    """p = log(e_a / e_b) / log(lambda_b / lambda_a) between successive wavelengths of an
    ``error_table`` (index: the longer wavelength of each pair): e ~ (l0 / lambda_w)^p."""
    wavelengths = errors.index.to_numpy(dtype=float)
    ratios = np.log(errors.to_numpy()[:-1] / errors.to_numpy()[1:])
    steps = np.log(wavelengths[1:] / wavelengths[:-1])[:, None]
    frame = pd.DataFrame(ratios / steps, index=errors.index[1:], columns=errors.columns)
    frame.index.name = "wavelength_over_l0"
    return frame


def moment_factors(position: np.ndarray, l0: float, re_over_l0: float) -> np.ndarray:
    """(d/n0) M_i - I per particle (N, 3: xx, yy, xy), M_i = sum_j r_ij r_ij^T W_ij / r_ij^2: the
    factor by which Eq. 5 and Eq. 15 scale a gradient, less the identity (0 on the lattice)."""
    re = re_over_l0 * l0
    n0 = lattice_constants(l0, re, DIMENSION).n0
    n = position.shape[0]
    nl = neighbours.build(position, re)
    factor = np.zeros((n, 3))
    out = np.zeros((n, 2))
    # Eq. 5's gradient of the linear field x is (d/n0) M e_x, of y (d/n0) M e_y: the columns of M
    operators.gradient(position, np.ascontiguousarray(position[:, 0]), nl.offsets, nl.neighbours, re, n0, DIMENSION,
                       0, n, out)
    factor[:, 0], factor[:, 2] = out[:, 0] - 1.0, out[:, 1]
    operators.gradient(position, np.ascontiguousarray(position[:, 1]), nl.offsets, nl.neighbours, re, n0, DIMENSION,
                       0, n, out)
    factor[:, 1] = out[:, 1] - 1.0
    return factor


def moment_anisotropy(position: np.ndarray, l0: float, re_over_l0: float, rows: np.ndarray) -> dict:
    """The mean and RMS over ``rows`` of ``moment_factors``. A mean different from 0 is a bias of
    the operators over the region (a fabric aligned by the flow), not noise."""
    chosen = moment_factors(position, l0, re_over_l0)[rows]
    return {"mean_xx": float(chosen[:, 0].mean()), "mean_yy": float(chosen[:, 1].mean()),
            "mean_xy": float(chosen[:, 2].mean()), "rms": float(np.sqrt(np.mean(chosen ** 2)))}


# The snapshot windows of tests/data/silo_2mm_snapshot_0.5s.csv, ((x0, x1), (y0, y1)) in m: the
# flowing channel above the 40 mm orifice (55-95 mm), and the zone beside the left wall that
# stands during the discharge (session 13: within 30 mm of each side wall at 80 mm).
SILO_WINDOWS = {"flowing": ((0.04, 0.11), (0.02, 0.12)), "stagnant": ((0.0, 0.05), (0.0, 0.12))}


def silo_windows(vtu_file, windows=SILO_WINDOWS) -> pd.DataFrame:
    """The grain particles of a silo output file (a .vtu of ``wcmps run``) inside each window:
    columns window, x_m, y_m, v_x_m_per_s, v_y_m_per_s (positions to 0.1 um, 5e-5 l0 at 2 mm)."""
    import pyvista

    mesh = pyvista.read(str(vtu_file))
    grains = np.asarray(mesh.point_data["kind"]) == FLUID
    position = np.asarray(mesh.points)[grains, :2]
    velocity = np.asarray(mesh.point_data["velocity"])[grains, :2]
    frames = []
    for name, ((x0, x1), (y0, y1)) in windows.items():
        keep = (position[:, 0] >= x0) & (position[:, 0] <= x1) & (position[:, 1] >= y0) & (position[:, 1] <= y1)
        frames.append(pd.DataFrame({"window": name, "x_m": position[keep, 0].round(7), "y_m": position[keep, 1].round(7),
                                    "v_x_m_per_s": velocity[keep, 0].round(5), "v_y_m_per_s": velocity[keep, 1].round(5)}))
    return pd.concat(frames, ignore_index=True)


def shear_transmission(position: np.ndarray, l0: float, re_over_l0: float, rows: np.ndarray,
                       planes: str = "vertical", count: int = 7) -> dict:
    """What the viscous term transmits in a simple shear, against what the rheology is told.

    The shear u = (0, x) (planes = "vertical": v_y varies across x, the shear of a silo's
    channel and of a side wall's layer) or u = (y, 0) ("horizontal"), unit rate, mu = 1 Pa s:
    - ``strain_rate``: the mean of 2||E|| over ``rows`` by Eq. 15, which the rheology uses to set
      mu = tau(gamma_dot) / gamma_dot (1 on the lattice), and ``corrected_strain_rate`` by the
      corrected operator (1 on any set);
    - ``laplacian_stress``: the shear stress Eq. 18 carries through ``count`` planes across the
      rows, per unit length: V / L sum_{i on the far side, j on the near side} 4d/(lambda n0)
      mu/2 (u_i - u_j) W_ij, V = l0^2 (1 on the lattice, sum_j W r^2 = lambda n0 by Eq. 8);
    - ``delivered``: laplacian_stress / strain_rate, the friction the material has over the one
      its law asks for (a granular mu = mu(I) p / gamma_dot transmits delivered x mu(I) p).
    position (N, 2) m; rows: the evaluated particles (``evaluated_rows``)."""
    re = re_over_l0 * l0
    constants = lattice_constants(l0, re, DIMENSION)
    n = position.shape[0]
    across, along = (0, 1) if planes == "vertical" else (1, 0)
    velocity = np.zeros((n, 2))
    velocity[:, along] = position[:, across]
    nl = neighbours.build(position, re)
    tensor, magnitude = np.zeros((n, 3)), np.zeros(n)
    rates = {}
    for name, corrected in (("strain_rate", False), ("corrected_strain_rate", True)):
        operators.strain_rate(position, velocity, np.ones(n, dtype=bool), np.zeros((n, 5)), np.ones((n, 2)), 1.0,
                              nl.offsets, nl.neighbours, re, constants.n0, DIMENSION, 0, n, tensor, magnitude, 0.0,
                              corrected)
        rates[name] = float(2.0 * magnitude[rows].mean())
    first = np.repeat(np.arange(n), np.diff(nl.offsets))
    second = nl.neighbours.astype(np.int64)
    distance = np.hypot(*(position[second] - position[first]).T)
    pair_weight = np.array([kernel_weight(r, re) for r in distance])  # Eq. 4, the solver's own kernel
    scale = 4.0 * DIMENSION / (constants.laplacian_lambda * constants.n0)
    low, high = position[rows].min(axis=0), position[rows].max(axis=0)
    inside_band = (position[first, along] >= low[along]) & (position[first, along] < high[along])
    stresses = []
    for plane in np.linspace(low[across], high[across], count):
        crossing = inside_band & (position[first, across] > plane) & (position[second, across] <= plane)
        pair_force = scale * 0.5 * pair_weight[crossing] * (velocity[first[crossing], along] - velocity[second[crossing], along])
        stresses.append(l0 * l0 * pair_force.sum() / (high[along] - low[along]))
    stress = float(np.mean(stresses))
    return {**rates, "laplacian_stress": stress, "delivered": stress / rates["strain_rate"]}
