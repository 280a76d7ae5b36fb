"""Where the solid walls are, for the corrections and checks made on fluid particles.

The walls of the container ``[0, width] x [0, height]`` are slabs ``thickness`` deep (the wall and
ghost rows) behind each solid face. The pressure of the wall and ghost particles keeps the bulk
out of them (METHOD.md section 6); ``cross_walls`` handles the particles that still get through
a face within a step:

* a particle that went deeper than an allowance behind a solid face (l0/2, the line of the wall
  particles; closer to the face, the wall pressure pushes back on its own) is put back onto the
  face, l0/2 clear of the wall particles, and loses its velocity into the wall (put back at the
  allowance itself it sat on the wall particles' line, was trapped there and was counted again
  every step: 29,000 corrections in a 1.5 s column collapse, 53 with the face): a perfectly
  inelastic particle-wall collision, the wall counterpart of the collision model of Koshizuka &
  Oka (1996). It catches isolated spray
  particles: with no neighbours they have p = 0 (Eq. 19), so no pressure can stop them. Every
  correction is counted and reported (run.json ``wall_collisions``).
* a particle that crossed the whole slab within one step moved several l0 in one step: the run
  is unstable, and the solver stops.

Only crossings count (in front of the face before the step, behind it after), so material that
flies over the top of a wall and falls outside the container is left alone, and so is material
passing through an open orifice gap.
"""

from __future__ import annotations

import numpy as np

AXIS = {"left": 0, "right": 0, "bottom": 1, "top": 1}
OUTWARD = {"left": -1.0, "right": 1.0, "bottom": -1.0, "top": 1.0}


def depth_behind(position: np.ndarray, side: str, width: float, height: float) -> np.ndarray:
    """Distance (m) behind the face of ``side`` (positive on the wall side); position (M, 2)."""
    face = {"left": 0.0, "right": width, "bottom": 0.0, "top": height}[side]
    return OUTWARD[side] * (position[:, AXIS[side]] - face)


def along_wall(position: np.ndarray, side: str, width: float, height: float, thickness: float,
               gap, orifice_open: bool) -> np.ndarray:
    """True where a point lies within the extent of ``side``'s wall, outside an open gap.
    Side walls span the container height (plus the corner below); bed and lid span the width
    plus both corners. gap: (wall, low, high), the span along the wall of the lattice columns the
    orifice removed (``wcmps.geometry.orifice_gap``), or None. It must be the cut, not the width
    asked: where the two differ, a grain falling past the cut's edge was taken for one crossing
    the bed and put back onto its face, in the gap's corner (a 2 mm silo whose 40 mm cut sat 1 mm
    right of the asked span blew up there at 1.35 n0), and a grain over the wall's last column
    was let into it."""
    x, y = position[:, 0], position[:, 1]
    if side in ("left", "right"):
        inside = (y > -thickness) & (y < height)
    else:
        inside = (x > -thickness) & (x < width + thickness)
    if gap is not None and orifice_open and gap[0] == side:
        along = x if side == "bottom" else y
        inside &= (along <= gap[1]) | (along >= gap[2])
    return inside


def cross_walls(before: np.ndarray, position: np.ndarray, velocity: np.ndarray,
                container: tuple[float, float], walls: tuple[str, ...], thickness: float,
                gap, orifice_open: bool, allowance: float) -> tuple[int, np.ndarray]:
    """Correct the particles that crossed a solid face this step (see the module docstring).

    before, position, velocity: (M, 2), positions before and after the step and the velocity;
    position and velocity are modified in place. ``allowance`` (m): how far behind the face a
    particle may go before it is corrected (to that depth). gap: the orifice's cut, as ``along_wall``.
    Returns (number of corrections, boolean mask (M,) of particles that crossed a whole wall slab).
    """
    width, height = container
    corrections = 0
    through = np.zeros(position.shape[0], dtype=bool)
    for side in walls:
        depth = depth_behind(position, side, width, height)
        crossed = (depth > allowance) & (depth_behind(before, side, width, height) <= allowance)
        if not crossed.any():
            continue
        crossed &= along_wall(position, side, width, height, thickness, gap, orifice_open)
        through |= crossed & (depth >= thickness)
        hit = np.flatnonzero(crossed & (depth < thickness))
        if hit.size == 0:
            continue
        k = AXIS[side]
        position[hit, k] -= OUTWARD[side] * depth[hit]  # onto the face, l0/2 clear of the wall row
        into_wall = hit[velocity[hit, k] * OUTWARD[side] > 0]
        velocity[into_wall, k] = 0.0
        corrections += int(hit.size)
    return corrections, through


# ------------------------------------------------------------------ wall conditions
#
# A fluid particle i sees a boundary neighbour j (wall or ghost row behind a solid face) in the
# viscous term (Eqs. 17-18) and the strain rate (Eq. 15) through a velocity difference u_j - u_i,
# set by j's wall condition (beta: the Morris et al. 1997 extrapolation factor, so that a
# velocity component that must vanish does so at the face itself):
#   no_slip    normal -beta u_i,n   tangential -beta u_i,t   (the paper's walls; both components 0 at
#                                                           the face, as before)
#   free_slip  normal 0             tangential 0
#   coulomb    normal 0             tangential -beta s_i u_i,t, s_i in [0, 1] from ``coulomb_stick``
# A free-slip or Coulomb wall is a frictional contact: it pushes on the material only through its
# pressure (Eq. 9 of the wall rows, which keeps the material out, METHOD.md section 6) and, for
# coulomb, pulls along the face with at most tan(delta_w) times that push. It has no viscous grip
# on the normal velocity: with one, a viscous layer hangs on the wall by its normal velocity
# (measured: a 20 mm block at 1e3 Pa s carried 60 % of its weight that way, so its pressure, and
# with it any friction built on the pressure, was 40 % of its weight). The tangential wall
# coupling is a drag coefficient times the no-slip one and only enters the diagonal of the
# implicit viscous system, which stays symmetric positive definite.
#
# Two schemes (numerics.wall_friction). lagged_drag: s_i from the slip at the start of the step
# (``coulomb_stick``), optionally re-evaluated from the solved slip (wall_friction_sweeps), an
# undamped fixed-point iteration; measured in the 5 mm silo it is not converged at one solve and
# oscillates with more (rate 24.9 / 26.5 / 25.6 kg/s/m at 1 / 2 / 3 solves), and with front/back
# walls it sticks wherever their split step stopped a grain (u = 0 at the start of the next step
# gives s = 1). split_step: free slip in the solve (s = 0), then the exact Coulomb update of the
# tangential velocity with the same cap (``coulomb_split_step``): no lag, no extra solve, and
# the matrix is the free-slip one (still symmetric positive definite).

from numba import njit, prange  # noqa: E402

from .kernel import pair_dx, weight  # noqa: E402

NO_SLIP, FREE_SLIP, COULOMB = 0, 1, 2
CONDITION_CODES = {"no_slip": NO_SLIP, "free_slip": FREE_SLIP, "coulomb": COULOMB}


@njit(inline="always", cache=True)
def no_slip_factor(position, i, j, wall_frame, beta_max):
    """Morris, Fox & Zhu (1997) no-slip extrapolation for the pair of fluid particle i and
    boundary particle j: j takes the velocity -(d_j / d_i) u_i, with d_j its depth behind its
    face and d_i the distance of i in front of it, so the velocity difference of the pair is
    -beta u_i with beta = min(beta_max, 1 + d_j / d_i). The velocity then passes through zero at
    the face itself, not somewhere inside the wall rows. beta_max <= 1 gives zero-velocity walls
    (beta = 1). Dimensionless."""
    if beta_max <= 1.0:
        return 1.0
    axis = int(wall_frame[j, 0])
    face = wall_frame[j, 1]
    outward = wall_frame[j, 2]
    depth = outward * (position[j, axis] - face)
    front = -outward * (position[i, axis] - face)
    if front <= 0.0:
        return beta_max
    return min(beta_max, 1.0 + max(depth, 0.0) / front)


@njit(inline="always", cache=True)
def wall_factors(position, i, j, wall_frame, stick, beta_max):
    """(f_x, f_y): the velocity difference of fluid particle i and boundary neighbour j is
    u_j - u_i = -(f_x u_i,x, f_y u_i,y) (see the comment above): beta along j's face normal,
    beta times the tangential factor of j's condition along its face. Dimensionless.
    stick: (N, 2), the Coulomb factor of particle i per velocity component."""
    beta = no_slip_factor(position, i, j, wall_frame, beta_max)
    axis = int(wall_frame[j, 0])
    condition = int(wall_frame[j, 3])
    tangent = 1 - axis
    if condition == NO_SLIP:
        normal = beta
        tangential = beta
    elif condition == FREE_SLIP:
        normal = 0.0
        tangential = 0.0
    else:
        normal = 0.0
        tangential = beta * stick[i, tangent]
    if axis == 0:
        return normal, tangential
    return tangential, normal


def wall_coupling_sum(l0: float, re: float, rows: int) -> float:
    """Z = sum over one column of boundary lattice points (depths (k + 1/2) l0 behind a straight
    face, k < rows) of sum_i W(r_ij, re) over the fluid lattice points i in front of the face.

    Then a_i = sum_{j boundary} W_ij / (l0 Z) (1/m) is the share of wall length per unit volume
    that fluid particle i stands for: on the lattice sum_i l0^2 a_i equals the wall's length, so
    a force per volume tan(delta) sigma_n a_i on each particle adds up to the Coulomb force
    tan(delta) * integral of sigma_n along the wall. Dimensionless."""
    reach = int(np.ceil(re / l0)) + 1
    xs = np.arange(-reach, reach + 1) * l0
    ys = (np.arange(0, reach + 1) + 0.5) * l0
    grid_x, grid_y = np.meshgrid(xs, ys)
    total = 0.0
    for k in range(rows):
        r = np.hypot(grid_x, grid_y + (k + 0.5) * l0)
        total += float(np.where(r < re, (1.0 - r / re) ** 3, 0.0).sum())
    return total


@njit(inline="always", cache=True)
def _wall_sums(position, pressure, is_fluid, wall_frame, beta_max, offsets, neighbours, re, i, period=0.0):
    """The Coulomb-wall sums of fluid particle i (see ``coulomb_stick``): for the bed (tangent x)
    and the side walls (tangent y), the no-slip drag sums sum_j beta_ij W_ij / 2, the weight sums
    sum_j W_ij, the friction sums sum_j tan(delta_j) W_ij, and the material pressure at each face
    (Pa, extrapolated along its normal, >= 0). Returns (drag_x, drag_y, weight_x, weight_y,
    friction_x, friction_y, pressure_bed, pressure_side); all zero without Coulomb neighbours."""
    drag_x = 0.0
    drag_y = 0.0
    weight_x = 0.0
    weight_y = 0.0
    friction_x = 0.0
    friction_y = 0.0
    material_pressure = pressure[i]
    material_weight = 1.0
    slope_x = 0.0  # sums of the one-sided pressure derivatives along x and y
    slope_y = 0.0
    moment_x = 0.0
    moment_y = 0.0
    front_bed = 0.0  # signed step from i to the bed's (or lid's) face along y, and to a side face along x, m
    front_side = 0.0
    for k in range(offsets[i], offsets[i + 1]):
        j = neighbours[k]
        dx = pair_dx(position, i, j, period)
        dy = position[j, 1] - position[i, 1]
        w = weight(np.sqrt(dx * dx + dy * dy), re)
        if w <= 0.0:
            continue
        if is_fluid[j]:
            material_pressure += pressure[j] * w
            material_weight += w
            f = w / (dx * dx + dy * dy)
            slope_x += (pressure[j] - pressure[i]) * dx * f
            moment_x += dx * dx * f
            slope_y += (pressure[j] - pressure[i]) * dy * f
            moment_y += dy * dy * f
            continue
        if int(wall_frame[j, 3]) != COULOMB:
            continue
        beta = no_slip_factor(position, i, j, wall_frame, beta_max)
        if int(wall_frame[j, 0]) == 1:  # bed or lid: tangent along x
            drag_x += 0.5 * beta * w
            weight_x += w
            friction_x += wall_frame[j, 4] * w
            front_bed = wall_frame[j, 1] - position[i, 1]  # signed: the step to the face along y
        else:  # side wall: tangent along y
            drag_y += 0.5 * beta * w
            weight_y += w
            friction_y += wall_frame[j, 4] * w
            front_side = wall_frame[j, 1] - position[i, 0]  # signed: the step to the face along x
    smoothed = material_pressure / material_weight
    # extrapolated to the face along its normal with the material's one-sided derivative
    d_y = slope_y / moment_y if moment_y > 0.0 else 0.0
    d_x = slope_x / moment_x if moment_x > 0.0 else 0.0
    pressure_bed = max(smoothed + d_y * front_bed, 0.0)
    pressure_side = max(smoothed + d_x * front_side, 0.0)
    return drag_x, drag_y, weight_x, weight_y, friction_x, friction_y, pressure_bed, pressure_side


@njit(inline="always", cache=True)
def _near_wall(is_fluid, offsets, neighbours, i):
    """Whether fluid particle i has a boundary particle in its list (a lookup per neighbour,
    where the wall sums cost a kernel evaluation: most particles are in the interior)."""
    for k in range(offsets[i], offsets[i + 1]):
        if not is_fluid[neighbours[k]]:
            return True
    return False


@njit(parallel=True, cache=True)
def coulomb_stick(position, velocity, viscosity, pressure, is_fluid, wall_frame, beta_max, offsets, neighbours,
                  re, scale, area_norm, start, stop, stick, period=0.0):
    """Coulomb wall friction as a cap on the no-slip wall traction, per fluid particle and
    velocity component (fills stick (N, 2) for start <= i < stop; 1 elsewhere is the caller's).

    For the Coulomb-wall neighbours j of i whose face is tangent to component t:
        no-slip drag      D_i,t = scale mu_i sum_j beta_ij W_ij / 2   (Pa s / m^2; the wall part
                          of Eq. 18 with mu_j = mu_i; scale = 4d/(lambda n0))
        normal force      N_i,t = P_face,i a_i,t  (N/m^3): the wall's push on i, which is its
                          pressure (a Coulomb wall has no viscous grip on the normal velocity, see
                          above). P_face,i = P_i + (x_face - x_i) dp/dx_n: the material pressure
                          smoothed over the fluid neighbours f as Eq. 16, P_i = (p_i + sum_f p_f W_if)
                          / (1 + sum_f W_if), carried to the face along its normal with the one-sided
                          derivative sum_f (p_f - p_i) x_n,if W_if / r^2 / sum_f x_n,if^2 W_if / r^2
                          (a particle stands up to re in front of the face, where the pressure is
                          lower by the gradient over that distance: 13 % under a 10-row block,
                          measured without it). The wall rows' own Eq. 9 pressure is not used:
                          half their neighbours are the boundary's fixed lattice, so they read low
                          (36 Pa under a 20 mm block whose weight is 170 Pa, measured).
        wall share        a_i,t = sum_j W_ij * area_norm               (1/m; ``wall_coupling_sum``)
        friction cap      F_i,t = tan(delta_w) N_i,t                      (N/m^3)
    The no-slip traction with the particle's present tangential speed is D |u_i,t|; if it
    exceeds the cap the wall slides and the drag is scaled by s = F / (D |u_i,t|), else s = 1
    (stick). The drag is lagged (this step's speed, the solve's new one): the scheme of implicit
    Coulomb friction, which can slow a particle to rest but never reverse it.
    area_norm = 1 / (l0 Z) (1/m). A particle with no boundary neighbour keeps stick = 1 (set by
    the caller) and is skipped after a scan of its list: most particles are in the interior,
    and the scan costs a lookup per neighbour where the sums cost a kernel evaluation."""
    for i in prange(start, stop):
        if not _near_wall(is_fluid, offsets, neighbours, i):
            continue
        drag_x, drag_y, weight_x, weight_y, friction_x, friction_y, pressure_bed, pressure_side = _wall_sums(
            position, pressure, is_fluid, wall_frame, beta_max, offsets, neighbours, re, i, period)
        drag_bed = scale * viscosity[i] * drag_x
        drag_side = scale * viscosity[i] * drag_y
        stick[i, 0] = _stick(drag_bed, velocity[i, 0], weight_x, friction_x, pressure_bed * weight_x * area_norm)
        stick[i, 1] = _stick(drag_side, velocity[i, 1], weight_y, friction_y, pressure_side * weight_y * area_norm)


def coulomb_split_step(position, velocity, pressure, is_fluid, wall_frame, offsets, neighbours, re, area_norm,
                       rho0, dt, start, stop, period=0.0):
    """The Coulomb walls' split step (``coulomb_velocity_update``), then the positions moved with
    the velocity change. Two passes: every particle's friction is computed from the positions
    before any of them moves (moving them inside the parallel loop let one thread read a
    neighbour's position while another wrote it, so two-thread runs differed from run to run)."""
    moved = np.zeros((stop, 2))
    coulomb_velocity_update(position, velocity, pressure, is_fluid, wall_frame, offsets, neighbours, re,
                            area_norm, rho0, dt, start, stop, moved, period)
    position[start:stop] += moved[start:stop]


@njit(parallel=True, cache=True)
def coulomb_velocity_update(position, velocity, pressure, is_fluid, wall_frame, offsets, neighbours, re, area_norm,
                            rho0, dt, start, stop, moved, period=0.0):
    """Coulomb wall friction as a split step (numerics.wall_friction = "split_step"): the solve
    treats Coulomb walls as free slip, then each fluid particle near one loses, per tangential
    component t, dt F_i,t / rho0 of its speed, F_i,t = tan(delta_w) P_face,i a_i,t (N/m^3, the
    friction cap of ``coulomb_stick``), stopping where that is more than its speed and never
    reversing it: the exact Coulomb update of the velocity the other forces made, as for the
    front and back walls (``front_back_friction``), with no lag and no iteration. The position
    change dt du goes to ``moved`` (N, 2); position is only read. velocity, position: (N, 2)."""
    for i in prange(start, stop):
        if not _near_wall(is_fluid, offsets, neighbours, i):
            continue
        drag_x, drag_y, weight_x, weight_y, friction_x, friction_y, pressure_bed, pressure_side = _wall_sums(
            position, pressure, is_fluid, wall_frame, 1.0, offsets, neighbours, re, i, period)  # drag sums unused here
        if weight_x > 0.0:
            cap = friction_x * pressure_bed * area_norm  # (sum tan W / sum W) * P * (sum W) * area_norm
            _coulomb_component(moved, velocity, i, 0, dt * cap / rho0, dt)
        if weight_y > 0.0:
            cap = friction_y * pressure_side * area_norm
            _coulomb_component(moved, velocity, i, 1, dt * cap / rho0, dt)


@njit(inline="always", cache=True)
def _coulomb_component(moved, velocity, i, k, loss, dt):
    """u_k <- sign(u_k) max(0, |u_k| - loss), and moved_k += dt (new - old); loss >= 0 (m/s)."""
    u = velocity[i, k]
    if u > 0.0:
        new = max(0.0, u - loss)
    else:
        new = min(0.0, u + loss)
    moved[i, k] += dt * (new - u)
    velocity[i, k] = new


@njit(inline="always", cache=True)
def _stick(drag, speed, weight_sum, friction_sum, normal_force):
    """s = min(1, F / (D |u|)) of ``coulomb_stick``, F = tan(delta) N from its weighted sums."""
    if weight_sum <= 0.0:
        return 1.0
    cap = (friction_sum / weight_sum) * normal_force
    demand = drag * abs(speed)
    if demand <= cap:
        return 1.0
    return max(cap, 0.0) / demand


@njit(parallel=True, cache=True)
def front_back_friction(position, velocity, mech_pressure, coefficient, dt, start, stop):
    """Coulomb friction of the front and back walls of a quasi-2-D cell of depth T, averaged over
    the depth: a force per volume -(2 tan(delta) sigma_n / T) u / |u| with sigma_n = K p_mech (the
    continuum's stress is isotropic but for its in-plane deviatoric part, so the out-of-plane
    normal stress on the front and back walls is the pressure, K = 1, the default; Eq. 16
    smoothing, clipped at 0; geometry.front_back_walls.normal_stress_ratio states another K).

    Applied as a split step at the end of the time step, to the velocity that all other forces
    (gravity, viscosity, pressure) have made: |u| <- max(0, |u| - dt b_i), b_i = coefficient
    p_mech,i, coefficient = 2 tan(delta) K / (rho0 T) (m^2/kg). This is the exact Coulomb update:
    it stops a particle whose speed the friction can take away within the step and never
    reverses one. (The form u / (1 + dt b / |u|) leaves a creep speed of about dt a^2 / (b - a)
    under a driving acceleration a < b.) The position moves with the velocity change, as in
    the corrector (r += dt du). velocity, position: (N, 2); mech_pressure: (N,) Pa."""
    for i in prange(start, stop):
        ux = velocity[i, 0]
        uy = velocity[i, 1]
        speed = np.sqrt(ux * ux + uy * uy)
        if speed <= 0.0:
            continue
        factor = max(0.0, 1.0 - dt * coefficient * mech_pressure[i] / speed)
        velocity[i, 0] = factor * ux
        velocity[i, 1] = factor * uy
        position[i, 0] += dt * (factor - 1.0) * ux
        position[i, 1] += dt * (factor - 1.0) * uy


@njit(parallel=True, cache=True)
def front_back_drag(velocity, mech_pressure, coefficient, rho0, dt, cap, start, stop, out):
    """The front/back walls' Coulomb force as a drag of the implicit viscous solve
    (numerics.front_back_friction = "implicit_drag"): the force per volume -rho0 b_i u_i / |u_i|
    of ``front_back_friction``, b_i = coefficient p_mech,i (m/s^2), written -D_i u_i with
    D_i = rho0 b_i / |u_i^n| (kg/(m^3 s)), |u^n| the speed at the start of the step (lagged, so
    the solve stays linear), and added to the diagonal D_c,ii of Eq. 18 (A = I + (dt/rho0)(D - C)).

    Why in the solve: as a split step after it, each grain loses at most its own speed, so where
    the near-rigid solve (couplings ~1e3 times the mass term at the viscosity cap) moves a block
    of grains together, the grains that friction stops give up less than their share and the block
    keeps moving; the answer then moved by 8 % each time dt halved (5 mm silo). In the solve the
    block feels the sum of its grains' friction. The speed is floored at dt b_i / cap, so
    dt D_i / rho0 <= cap: a grain the friction holds (driving acceleration a < b) creeps at
    a dt / cap instead of stopping (Coulomb regularised by the time step; it vanishes with dt).
    velocity: (N, 2) m/s; mech_pressure: (N,) Pa; out: (N,) the D_i of rows [start, stop)."""
    for i in prange(start, stop):
        b = coefficient * max(mech_pressure[i], 0.0)
        speed = np.sqrt(velocity[i, 0] ** 2 + velocity[i, 1] ** 2)
        out[i] = rho0 * b / max(speed, dt * b / cap) if b > 0.0 else 0.0
