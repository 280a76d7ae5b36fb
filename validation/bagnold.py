"""Steady mu(I) flow down a rough incline: Bagnold's profile and Pouliquen's flow rule (issue 9).

The scene: an infinite layer H deep (geometry.periodic, a period of 12 spacings) on a no-slip
bed inclined at theta (gravity [g sin(theta), -g cos(theta)]), the silo's mu(I) material
(validation/cases/silo/scene.toml: rho = 950 kg/m^3, mu_s = tan 0.35, mu_2 = tan 32.76 deg,
I0 = 0.279, d = 2 mm, rho_s = 950 / 0.6) and numerics (c0 = 15 m/s, CFL 0.5, beta 0.97,
implicit viscosity), starting from rest on the lattice.

Analytic steady state (GDR MiDi 2004; Forterre & Pouliquen 2008, Annu. Rev. Fluid Mech. 40:1):
the shear stress over the normal stress is tan(theta) at every depth, so mu(I) = tan(theta)
fixes I = I0 (tan theta - mu_s) / (mu_2 - tan theta) through the layer; with the lithostatic
p = rho g cos(theta) (H - z) and phi = rho / rho_s,
    du/dz = (I / d) sqrt(phi g cos(theta) (H - z)),
    u(z) = (2/3) (I / d) sqrt(phi g cos(theta)) (H^(3/2) - (H - z)^(3/2))       (Bagnold),
    u_mean = (3/5) u(H) = (2/5) (I / d) sqrt(phi g cos(theta)) H^(3/2)          (flow rule),
i.e. Fr = u_mean / sqrt(g H cos(theta)) = (2/5) I sqrt(phi) H / d. The approach to it is slow:
linearising mu(I) about I gives a relaxation time of about u_mean / (g cos(theta) I mu'(I))
= 1.0 s at theta = 25 deg, H = 40 mm (mu'(I) = (mu_2 - mu_s) I0 / (I0 + I)^2).

``measure`` records every ``sample`` s, until end_time or until the run fails (``failure`` then
says why): the mean down-slope speed beside the 1-D continuum's (``continuum_transient``), the
mean nearest-neighbour distance (in l0: 1 on the lattice; a scrambled arrangement has less), and
who holds the layer back (``load_shares``: the viscous term or the pressure term); and the final
profile.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.spatial import cKDTree

from wcmps import geometry, operators, rheology, scene as scene_module, solver
from wcmps.errors import SimulationError

G = 9.81
MATERIAL = {"density": 950.0, "rheology": "mu_i", "friction_angle": 0.35,
            "friction_angle_2": 0.5717698629533423, "i0": 0.279, "grain_diameter": 0.002,
            "solid_density": 950.0 / 0.6, "mu_max": 1.0e4}
NUMERICS = {"sound_speed": 15.0, "beta": 0.97, "cfl": 0.5, "viscosity_treatment": "implicit"}
PERIOD_COLUMNS = 12  # the fewest spacings that 3 (re + skin) = 10.2 l0 allows, rounded up


def period_columns(numerics: dict | None) -> int:
    """The period in spacings: PERIOD_COLUMNS, or more where a larger kernel radius needs it (the
    scene check asks for a period of at least 3 (radius + skin), the radius the larger of re and
    the number density's); e.g. 13 at re = 4.0 l0."""
    numerics = {"re_over_l0": 3.1, **(numerics or {})}
    reach = scene_module.support_over_l0(numerics) + numerics.get("neighbour_skin", 0.3)
    return max(PERIOD_COLUMNS, math.ceil(3.0 * reach - 1e-9))


def inertial_number(theta: float, material: dict = MATERIAL) -> float:
    """I with mu(I) = tan(theta) (dimensionless); theta in rad, between the two friction angles."""
    mu_s, mu_2 = math.tan(material["friction_angle"]), math.tan(material["friction_angle_2"])
    mu = math.tan(theta)
    if not mu_s < mu < mu_2:
        raise ValueError(f"theta = {math.degrees(theta):.2f} deg: steady flow needs tan(theta) in ({mu_s:.3f}, {mu_2:.3f})")
    return material["i0"] * (mu - mu_s) / (mu_2 - mu)


def flow_rule_sensitivity(theta: float, material: dict = MATERIAL) -> float:
    """S = d ln I / d ln mu at mu = tan(theta) (dimensionless; theta in rad): the factor by which
    the flow rule's speed, proportional to I, magnifies a relative error in the friction the layer
    holds. From I = I0 (mu - mu_s) / (mu_2 - mu): S = mu (1 / (mu - mu_s) + 1 / (mu_2 - mu));
    7.24 at 25 deg for the silo's material, so 1 % in the friction is 7 % in the speed."""
    mu = math.tan(theta)
    mu_s, mu_2 = math.tan(material["friction_angle"]), math.tan(material["friction_angle_2"])
    return mu * (1.0 / (mu - mu_s) + 1.0 / (mu_2 - mu))


def held_friction(speed_over_flow_rule: float, theta: float, material: dict = MATERIAL) -> float:
    """The friction, over tan(theta), of a layer whose law has Bagnold's form and whose mean speed
    is the given fraction of the flow rule's (dimensionless): mu(I) at I = I_rule times that
    fraction. In steady flow the weight fixes the stress ratio at tan(theta), so what departs from
    1 is the friction the discretisation makes the layer hold at the law's I."""
    inertial = inertial_number(theta, material) * speed_over_flow_rule
    mu = rheology.friction_coefficient(inertial, math.tan(material["friction_angle"]),
                                       math.tan(material["friction_angle_2"]), material["i0"])
    return mu / math.tan(theta)


def bagnold_profile(z: np.ndarray, depth: float, theta: float, material: dict = MATERIAL) -> np.ndarray:
    """u(z) (m/s) of the steady layer, z (m) above the bed, depth H (m)."""
    scale = (2.0 / 3.0) * inertial_number(theta, material) / material["grain_diameter"] * math.sqrt(
        material["density"] / material["solid_density"] * G * math.cos(theta))
    return scale * (depth**1.5 - np.clip(depth - z, 0.0, None) ** 1.5)


def flow_rule_speed(depth: float, theta: float, material: dict = MATERIAL) -> float:
    """Depth-averaged speed of the steady layer (m/s): 3/5 of the surface speed."""
    return 0.6 * float(bagnold_profile(np.array([depth]), depth, theta, material)[0])


def continuum_transient(theta_deg: float, depth: float = 0.04, times: np.ndarray | None = None,
                        cells: int = 200, dt: float = 2.0e-4, material: dict = MATERIAL) -> np.ndarray:
    """The mean down-slope speed (m/s) at ``times`` (s) of the same layer as a 1-D continuum,
    started from rest: the depth-resolved simple shear flow u(z, t) of the mu(I) law with the
    solver's regularisation (mu_eff = min(mu(I) p / gamma_dot, mu_max)) and the lithostatic
    p = rho g cos(theta) (H - z),

        rho du/dt = rho g sin(theta) + d/dz (mu_eff du/dz),   u(0) = 0,  du/dz(H) = 0,

    by finite volumes (``cells`` layers) and backward Euler with mu_eff lagged by a step (the
    solver's own linearisation; first order in dt). It is the reference for the particle run's
    whole approach to the flow rule, not just its end: in 1-D simple shear nothing but the
    rheology sets the speed. Its steady state is ``bagnold_profile`` (a test checks it)."""
    from scipy.linalg import solve_banded

    theta = math.radians(theta_deg)
    times = np.arange(0.0, 7.01, 0.25) if times is None else np.asarray(times, dtype=float)
    rho, h = material["density"], depth / cells
    viscosity = rheology.MODELS["mu_i"].bind(material)  # the solver's own law: (||E||, p, out) -> mu_eff
    faces = np.arange(1, cells) * h  # interior faces between cells k-1 and k, z above the bed
    # the bed face, then the interior faces between cells k-1 and k
    pressure = rho * G * math.cos(theta) * (depth - np.concatenate([[0.0], faces]))
    mu = np.empty(cells)
    u = np.zeros(cells)  # cell centres at (k + 1/2) h
    out, t = [], 0.0
    for target in times:
        while t < target - 1e-12:
            shear = np.concatenate([[abs(u[0]) / (0.5 * h)], np.abs(np.diff(u)) / h])  # gamma_dot at the faces
            viscosity(0.5 * shear, pressure, mu)  # the law takes ||E|| = gamma_dot / 2
            conductance = np.concatenate([[mu[0] / (0.5 * h)], mu[1:] / h, [0.0]]) * dt / (rho * h)
            bands = np.zeros((3, cells))
            bands[1] = 1.0 + conductance[:-1] + conductance[1:]
            bands[0, 1:] = -conductance[1:-1]
            bands[2, :-1] = -conductance[1:-1]
            u = solve_banded((1, 1), bands, u + dt * G * math.sin(theta))
            t += dt
        out.append(float(u.mean()))
    return np.array(out)


def layer_scene(theta_deg: float, depth: float = 0.04, l0: float = 0.002, end_time: float = 7.0,
                numerics: dict | None = None, material: dict | None = None, columns: int | None = None):
    """The periodic incline scene (module docstring); ``numerics`` / ``material`` override keys;
    ``columns``: the period in spacings (default ``period_columns``; the scene check refuses fewer)."""
    theta = math.radians(theta_deg)
    width = (columns or period_columns(numerics)) * l0
    raw = {
        "scene": {"name": "bagnold"},
        "geometry": {"width": width, "height": 2 * depth, "walls": ["bottom"], "periodic": True},
        "block": [{"x": [0.0, width], "y": [0.0, depth]}],
        "material": dict(MATERIAL, **(material or {})),
        "numerics": dict(NUMERICS, l0=l0, end_time=end_time, output_interval=end_time,
                         gravity=[G * math.sin(theta), -G * math.cos(theta)], **(numerics or {})),
    }
    return scene_module.from_dict(raw)


def _nearest_neighbour_mean(position: np.ndarray, period: float, l0: float) -> tuple[float, float]:
    """Mean and smallest distance to the nearest other particle, in l0 (periodic in x)."""
    wrapped = position.copy()
    wrapped[:, 0] %= period
    wrapped[:, 1] -= wrapped[:, 1].min()  # the tree's box starts at 0: a grain on the bed line may sit at y < 0
    span = wrapped[:, 1].max() + 10 * l0
    distance = cKDTree(wrapped, boxsize=[period, 10 * span]).query(wrapped, k=2)[0][:, 1]
    return float(distance.mean() / l0), float(distance.min() / l0)


def _downslope_accelerations(state: solver.State, c: solver.Constants) -> tuple[np.ndarray, np.ndarray] | None:
    """The down-slope acceleration of each fluid particle from the last step's viscous solve and
    from the pressure-gradient term, over g sin(theta) (dimensionless, (N_fluid,) each; -1
    balances a particle's weight); None before the first step."""
    p = state.particles
    s = p.first_fluid
    if state.viscous_change is None or state.last_dt == 0.0:
        return None
    grad = np.zeros((p.count, 2))
    # dt_hint 0: rebuilds only where the next step would have rebuilt the same list anyway
    solver.pressure_gradient(p, c, solver.ensure_neighbours(state, c, 0.0), grad)
    along = c.gravity[0]
    return state.viscous_change[s:, 0] / state.last_dt / along, -grad[s:, 0] / c.rho0 / along


def load_shares(state: solver.State, c: solver.Constants, depth: float) -> dict | None:
    """Who holds the layer back: the mean down-slope acceleration of the fluid particles from the
    last step's viscous solve and from the pressure-gradient term, each over g sin(theta)
    (dimensionless; a share of -1 balances gravity), in the top, middle and bottom third of the
    depth: {"viscous": [top, middle, bottom], "pressure": [...]}. In the continuum the pressure
    is a function of depth only, so its share is 0 and the viscous share -1 in steady flow; a
    pressure share says the particle arrangement carries shear through its pressure. None before
    the first step."""
    accelerations = _downslope_accelerations(state, c)
    if accelerations is None:
        return None
    viscous, pressure = accelerations
    p = state.particles
    third = np.minimum((p.position[p.first_fluid:, 1] / (depth / 3.0)).astype(int), 2)  # 0 bottom, 1 middle, 2 top
    shares = {"viscous": [], "pressure": []}
    for band in (2, 1, 0):
        inside = third == band
        shares["viscous"].append(round(float(viscous[inside].mean()), 3) if inside.any() else None)
        shares["pressure"].append(round(float(pressure[inside].mean()), 3) if inside.any() else None)
    return shares


def plane_shares(state: solver.State, c: solver.Constants, rows: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The viscous and the pressure term's down-slope force on all the particles above each
    plane z = k l0 (k = 0 .. rows - 1), over those particles' down-slope weight, minus signs
    dropped ((rows,) each, NaN above the layer): in steady flow the continuum has 1 and 0 (the
    weight above a plane is carried by the shear stress on it). From the last step's viscous
    change and the pressure gradient at the step's end (which equals the corrector's grad p^{n+1}
    at r* to 4e-5 of the weight, measured). None before the first step."""
    accelerations = _downslope_accelerations(state, c)
    if accelerations is None:
        return None
    viscous, pressure = accelerations
    y = state.particles.position[state.particles.first_fluid:, 1]
    order = np.argsort(-y)
    above = np.searchsorted(-y[order], -np.arange(rows) * c.l0, side="right")  # count with y >= plane
    shares = []
    for acceleration in (viscous, pressure):
        cumulative = np.concatenate([[0.0], np.cumsum(acceleration[order])])
        with np.errstate(invalid="ignore", divide="ignore"):
            shares.append(np.where(above > 0, -cumulative[above] / above, np.nan))
    return shares[0], shares[1]


def law_inputs(state: solver.State, c: solver.Constants, theta: float, rows: int) -> dict:
    """What the granular law reads in the discrete layer, row by row (issue 11: the operators'
    errors on the particles' actual, flowing positions); rows l0 tall from the bed up, each entry
    (rows,), NaN where a row is empty. In the continuum both are 1:

    - "strain_rate_read": Eq. 15's du/dz of the linear shear u = (y, 0) evaluated at the actual
      positions (2 E_xy, 1/s per 1/s);
    - "mech_over_lithostatic": p_mech (Eq. 16) over rho g cos(theta) times the mass above per area
      (the lithostatic pressure the weight fixes).
    With ``plane_shares`` (who carries the weight) this is the window's "force_budget" in
    ``measure``. A friction error of eps moves the speed by flow_rule_sensitivity * eps."""
    from wcmps.particles import FLUID

    p = state.particles
    s = p.first_fluid
    nl = solver.ensure_neighbours(state, c, 0.0)
    y = p.position[s:, 1]
    row = np.floor(y / c.l0).astype(int)
    is_fluid = p.kind == FLUID
    shear = np.zeros_like(p.velocity)
    shear[s:, 0] = p.position[s:, 1]
    tensor, magnitude = np.zeros((p.count, 3)), np.zeros(p.count)
    _strain_rate_of(p, c, nl, is_fluid, shear, tensor, magnitude)
    mech = np.zeros(p.count)
    operators.mech_pressure(p.position, p.pressure, nl.offsets, nl.neighbours, c.re, s, p.count, mech, c.period)
    rank = np.empty(y.size)
    rank[np.argsort(-y)] = np.arange(y.size)
    lithostatic = G * math.cos(theta) * c.particle_mass * (rank + 0.5) / c.period  # Pa: the mass above per area
    return {"strain_rate_read": _row_means(2.0 * tensor[s:, 2], row, rows),
            "mech_over_lithostatic": _row_means(mech[s:], row, rows) / _row_means(lithostatic, row, rows)}


def _strain_rate_of(p, c: solver.Constants, nl, is_fluid: np.ndarray, velocity: np.ndarray,
                    tensor: np.ndarray, magnitude: np.ndarray) -> None:
    """Eq. 15 (or the scene's corrected form) of ``velocity`` (N, 2) at the particles' positions,
    the walls' conditions as the solver applies them with a stuck wall (factors 1)."""
    stick = np.ones((p.count, 2))
    operators.strain_rate(p.position, velocity, is_fluid, p.wall_frame, stick, c.no_slip_beta_max,
                          nl.offsets, nl.neighbours, c.re, c.n0, 2, p.first_fluid, p.count, tensor,
                          magnitude, c.period, c.corrected_strain_rate)


def _row_means(values: np.ndarray, row: np.ndarray, rows: int) -> np.ndarray:
    """Mean of values (N_fluid,) per row index (N_fluid,) in [0, rows), NaN where a row is empty."""
    inside = (row >= 0) & (row < rows)
    total = np.bincount(row[inside], values[inside], minlength=rows)
    count = np.bincount(row[inside], minlength=rows)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def steady_state_forces(theta_deg: float = 25.0, depth: float = 0.04, l0: float = 0.002,
                        numerics: dict | None = None) -> dict:
    """The viscous force the solver's operators give the exact steady state, row by row.

    The layer on its lattice is given Bagnold's velocity (``bagnold_profile``) and the
    lithostatic pressure rho g cos(theta) (H - y) (boundary rows included, as the equation of
    state gives them under a resting layer); the viscosity follows from the solver's own update
    (strain rate, Eq. 16, the law), and the down-slope viscous force per volume, averaged per
    lattice row, is divided by rho g sin(theta). In the continuum it is -1 at every depth: where
    it is not, the discretisation does not hold the analytic state in equilibrium. Returns
    {"z_m": row centres, "laplacian": Eq. 18's ratios, "stress": numerics.viscous_form = "stress"'s}
    (numerics: the scene overrides, e.g. pair_viscosity; viscous_form is set here).
    """
    from wcmps import operators, stress_divergence
    from wcmps.particles import FLUID

    theta = math.radians(theta_deg)
    numerics = dict(numerics or {}, viscous_form="stress")
    scene = layer_scene(theta_deg, depth, l0, 1.0, numerics)
    particles, _ = geometry.build(scene)
    c = solver.Constants.from_scene(scene)
    state = solver.new_state(particles)
    p = state.particles
    fluid = slice(p.first_fluid, p.count)
    rho = scene.material.density
    y = p.position[:, 1]
    p.velocity[fluid, 0] = bagnold_profile(np.clip(y[fluid], 0.0, depth), depth, theta)
    p.pressure[:] = rho * G * math.cos(theta) * np.maximum(depth - y, 0.0)
    nl = solver.ensure_neighbours(state, c, 0.0)
    is_fluid = p.kind == FLUID
    stick = solver.wall_stick(state, c, nl, is_fluid)
    solver.update_viscosity(state, c, nl, False, is_fluid, stick)
    stress = stress_divergence.force(p.velocity, p.viscosity, solver.stress_geometry(p, c, nl, is_fluid, stick),
                                     p.first_fluid)
    laplacian = np.zeros((p.count, 2))
    operators.viscous_force(p.position, p.velocity, p.viscosity, is_fluid, p.wall_frame, stick, c.no_slip_beta_max,
                            nl.offsets, nl.neighbours, c.re, c.n0, c.laplacian_lambda, 2, p.first_fluid, p.count,
                            c.pair_viscosity == "arithmetic", laplacian, c.period)
    weight = rho * G * math.sin(theta)
    rows = np.rint((y[fluid] - 0.5 * l0) / l0).astype(int)
    result = {"z_m": [], "laplacian": [], "stress": []}
    for row in range(rows.max() + 1):
        inside = rows == row
        result["z_m"].append(round((row + 0.5) * l0, 6))
        result["laplacian"].append(float(laplacian[fluid][inside, 0].mean() / weight))
        result["stress"].append(float(stress[fluid][inside, 0].mean() / weight))
    return result


def binned_profile(position: np.ndarray, velocity: np.ndarray, l0: float, rows: int) -> np.ndarray:
    """Mean down-slope speed (m/s) of the particles in each of ``rows`` bins l0 tall from the bed
    up, (rows,); NaN for an empty bin. position, velocity: (N, 2) of the fluid particles."""
    return _row_means(velocity[:, 0], np.floor(position[:, 1] / l0).astype(int), rows)


def window_summary(profiles: list[np.ndarray], speeds: list[float], depth: float, l0: float, theta: float) -> dict:
    """The time-averaged state over the averaging window: the mean speed, its range, the profile
    per bin beside Bagnold's, and the profile's shape error. The shape is u / u_mean against
    Bagnold's own u / u_mean: it does not depend on the level of mu(I), only on the law's form, so
    it is told apart from the flow rule's speed (which mu(I)'s flatness makes sensitive:
    ``flow_rule_sensitivity``)."""
    profile = _nan_mean(np.array(profiles))
    centres = (np.arange(profile.size) + 0.5) * l0
    filled = np.isfinite(profile) & (centres < depth)
    exact = bagnold_profile(centres[filled], depth, theta)
    simulated = profile[filled]
    shape_error = simulated / simulated.mean() - exact / exact.mean()
    return {"samples": len(speeds), "mean_speed_m_per_s": float(np.mean(speeds)),
            "mean_speed_over_flow_rule": float(np.mean(speeds)) / flow_rule_speed(depth, theta),
            "held_friction_over_tan_theta": held_friction(float(np.mean(speeds)) / flow_rule_speed(depth, theta), theta),
            "speed_range_over_flow_rule": [float(min(speeds)) / flow_rule_speed(depth, theta),
                                           float(max(speeds)) / flow_rule_speed(depth, theta)],
            "shape_rms_error": float(np.sqrt(np.mean(shape_error**2))),
            "shape_max_error": float(np.abs(shape_error).max()),
            "profile": {"z_m": centres[filled].round(6).tolist(), "simulated_m_per_s": simulated.round(5).tolist(),
                        "bagnold_m_per_s": exact.round(5).tolist()}}


def _nan_mean(stacked: np.ndarray) -> np.ndarray:
    """Mean over the first axis of (samples, rows), skipping NaN (an empty row in a sample); NaN
    where a row was empty in every sample (without numpy's warning for an all-NaN column)."""
    seen = np.isfinite(stacked).sum(axis=0)
    return np.where(seen > 0, np.nansum(stacked, axis=0) / np.maximum(seen, 1), np.nan)


def _mean_budget(samples: list[dict], depth: float, l0: float, step_shares: dict) -> dict | None:
    """The window's force budget: the mean of ``law_inputs`` over its samples, per row, and the
    viscous and pressure shares (``plane_shares``) as their time-weighted mean over every step of
    the window (``step_shares``: sums of dt times the shares, and of dt). Not the shares of the
    sampled states: a sample follows a step shortened to land on its time, and there the viscous
    share reads 1.022 where the mean over every step is 0.9985 (session 22, 3.1 l0, 20 rows).
    Each entry also gets its mean over the bulk rows (from 2 l0 above the bed to 4 l0 below the
    surface, away from the bed's and the free surface's truncated kernels). None without a
    sample or a step."""
    if not samples or step_shares["time"] == 0.0:
        return None
    means = {key: _nan_mean(np.array([sample[key] for sample in samples])) for key in samples[0]}
    means["viscous_share"] = step_shares["viscous"] / step_shares["time"]
    means["pressure_share"] = step_shares["pressure"] / step_shares["time"]
    rows = len(means["viscous_share"])
    centres = (np.arange(rows) + 0.5) * l0
    bulk = (centres > 2 * l0) & (centres < depth - 4 * l0)
    result = {"row_centre_m": centres.round(6).tolist()}
    for key, mean in means.items():
        result[key] = [None if not np.isfinite(v) else round(float(v), 5) for v in mean]
        inside = mean[bulk][np.isfinite(mean[bulk])]
        result[f"{key}_bulk_mean"] = float(inside.mean()) if inside.size else None
    return result


def measure(theta_deg: float = 25.0, depth: float = 0.04, l0: float = 0.002, end_time: float = 7.0,
            sample: float = 0.25, numerics: dict | None = None, material: dict | None = None,
            average_from: float | None = None, columns: int | None = None, budget: bool = True) -> dict:
    """Run the layer from rest and compare it with the steady analytic state (SI units).
    average_from (s): also average the mean speed and the binned profile over the samples from
    then to end_time ("window"), where the Xu-shifted layer's speed wanders by a few % from one
    second to the next, so a single last state says less than the window's mean; with it the
    window's "force_budget" (``_mean_budget``), whose shares are summed over every step of the
    window (one more pressure gradient per step there; ``budget=False`` leaves it out, and the
    window's "force_budget" is then None). columns: the period in spacings (``layer_scene``)."""
    scene = layer_scene(theta_deg, depth, l0, end_time, numerics, material, columns)
    particles, _ = geometry.build(scene)
    c = solver.Constants.from_scene(scene)
    state = solver.new_state(particles)
    history = []
    window_profiles, window_speeds, window_inputs = [], [], []
    step_shares = {"viscous": 0.0, "pressure": 0.0, "time": 0.0}  # time-weighted sums over every step
    theta = math.radians(theta_deg)
    rows = int(math.ceil(depth / l0)) + 2

    def record(st, _c):
        p = st.particles
        u = p.velocity[p.first_fluid:, 0]
        if average_from is not None and st.time >= average_from - 1e-9:
            window_profiles.append(binned_profile(p.position[p.first_fluid:], p.velocity[p.first_fluid:], l0, rows))
            window_speeds.append(float(u.mean()))
            if budget:
                window_inputs.append(law_inputs(st, c, theta, rows))
        spacing, closest = _nearest_neighbour_mean(p.position[p.first_fluid:], c.period, l0)
        history.append({"time_s": round(st.time, 6), "mean_speed_m_per_s": float(u.mean()),
                        "mean_nearest_neighbour_l0": spacing, "closest_pair_l0": closest,
                        "downslope_load_share": load_shares(st, c, depth)})

    def accumulate(st, _c):
        # the steps that start inside the window: the one ending at average_from acted before it
        if st.last_dt == 0.0 or st.time - st.last_dt < average_from - 1e-9:
            return
        shares = plane_shares(st, c, rows)
        if shares is not None:
            step_shares["viscous"] = step_shares["viscous"] + st.last_dt * shares[0]
            step_shares["pressure"] = step_shares["pressure"] + st.last_dt * shares[1]
            step_shares["time"] += st.last_dt

    start = time.perf_counter()
    failure = None
    try:
        schedules = [solver.Schedule(record, interval=sample)]
        if average_from is not None and budget:  # the window's shares, summed over every step
            schedules.append(solver.Schedule(accumulate, every=1))
        solver.run(state, c, end_time, schedules)
    except SimulationError as error:  # a variant that blows up is a result too: keep its history
        failure = str(error)
    wall = time.perf_counter() - start
    continuum = continuum_transient(theta_deg, depth, [h["time_s"] for h in history],
                                    material=dict(MATERIAL, **(material or {})))
    for entry, speed in zip(history, continuum):
        entry["continuum_mean_speed_m_per_s"] = float(speed)

    p = state.particles
    y, u = p.position[p.first_fluid:, 1], p.velocity[p.first_fluid:, 0]
    edges = np.arange(0.0, y.max() + l0, l0)
    centres, simulated = [], []
    for low, high in zip(edges[:-1], edges[1:]):
        inside = (y >= low) & (y < high)
        if inside.any():
            centres.append(float(y[inside].mean()))
            simulated.append(float(u[inside].mean()))
    centres = np.array(centres)
    exact = bagnold_profile(centres, depth, theta)
    expected_mean = flow_rule_speed(depth, theta)
    return {
        "theta_deg": theta_deg, "depth_m": depth, "l0_m": l0, "end_time_s": end_time,
        "inertial_number": inertial_number(theta), "flow_rule_mean_speed_m_per_s": expected_mean,
        "mean_speed_m_per_s": float(u.mean()), "mean_speed_over_flow_rule": float(u.mean()) / expected_mean,
        "profile_rms_error_over_surface_speed": float(np.sqrt(np.mean((np.array(simulated) - exact) ** 2))
                                                      / bagnold_profile(np.array([depth]), depth, theta)[0]),
        "failure": failure, "steps": state.step, "wall_seconds": wall, "wall_collisions": state.wall_collisions,
        "history": history,
        "profile": {"z_m": centres.round(6).tolist(), "simulated_m_per_s": np.round(simulated, 5).tolist(),
                    "bagnold_m_per_s": exact.round(5).tolist()},
        "window": (window_summary(window_profiles, window_speeds, depth, l0, theta)
                   | {"from_s": average_from,
                      "force_budget": _mean_budget(window_inputs, depth, l0, step_shares)}
                   if window_speeds else None),
    }
