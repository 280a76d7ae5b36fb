"""Cell-linked-list neighbour search producing a compressed (CSR) Verlet list.

The domain's bounding box is cut into square cells of side >= the search radius, particles are
bucketed by a counting sort, and each particle scans the 3 x 3 block of cells around its own.
The result lists, for every particle i, all j != i with |r_j - r_i| < radius, as
``neighbours[offsets[i]:offsets[i+1]]``. The solver searches with radius re + skin and reuses the
list until particles have moved by half the skin (a Verlet list), recomputing distances on use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .kernel import pair_dx

MAX_CELLS = 50_000_000  # a larger grid means particles flew far away: refuse rather than swap


@dataclass
class NeighbourList:
    """CSR neighbour list. offsets: (N+1,) int64; neighbours: (offsets[-1],) int32;
    radius: the search radius in m; reference_positions: (N, 2) positions at build time."""

    offsets: np.ndarray
    neighbours: np.ndarray
    radius: float
    reference_positions: np.ndarray

    @property
    def mean_neighbours(self) -> float:
        n = self.offsets.shape[0] - 1
        return float(self.offsets[-1]) / max(n, 1)


@njit(cache=True)
def _bucket(position, origin_x, origin_y, cell_x, cell_y, cells_x, cells_y, period):
    """Counting sort of particles into cells of cell_x by cell_y (m). Returns (cell_start
    (ncell+1,), order (N,)). period > 0: x is taken modulo the period (origin_x = 0)."""
    n = position.shape[0]
    cell_of = np.empty(n, dtype=np.int64)
    counts = np.zeros(cells_x * cells_y + 1, dtype=np.int64)
    for i in range(n):
        cx = _cell_x(position[i, 0], origin_x, cell_x, cells_x, period)
        cy = int((position[i, 1] - origin_y) / cell_y)
        cy = min(max(cy, 0), cells_y - 1)
        c = cy * cells_x + cx
        cell_of[i] = c
        counts[c + 1] += 1
    for c in range(cells_x * cells_y):
        counts[c + 1] += counts[c]
    cell_start = counts.copy()
    fill = counts[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cell_of[i]
        order[fill[c]] = i
        fill[c] += 1
    return cell_start, order


@njit(inline="always", cache=True)
def _cell_x(x, origin_x, cell_x, cells_x, period):
    """Column of the cell holding x: clamped to the grid, or wrapped when period > 0."""
    if period > 0.0:
        return int(math.floor((x % period) / cell_x)) % cells_x
    return min(max(int((x - origin_x) / cell_x), 0), cells_x - 1)


@njit(parallel=True, cache=True)
def _scan(position, radius, origin_x, origin_y, cell_x, cell_y, cells_x, cells_y, cell_start, order,
          offsets, neighbours, count_only, period):
    """Visit the 3 x 3 cells around each particle; count (count_only) or write its neighbours.
    period > 0: the columns wrap around and distances use the nearest image (kernel.pair_dx)."""
    n = position.shape[0]
    radius2 = radius * radius
    for i in prange(n):
        yi = position[i, 1]
        cx = _cell_x(position[i, 0], origin_x, cell_x, cells_x, period)
        cy = min(max(int((yi - origin_y) / cell_y), 0), cells_y - 1)
        found = 0
        write = offsets[i]
        for gy in range(max(cy - 1, 0), min(cy + 2, cells_y)):
            for step_x in range(-1, 2):
                gx = cx + step_x
                if period > 0.0:
                    gx %= cells_x
                elif gx < 0 or gx >= cells_x:
                    continue
                c = gy * cells_x + gx
                for k in range(cell_start[c], cell_start[c + 1]):
                    j = order[k]
                    if j == i:
                        continue
                    dx = pair_dx(position, i, j, period)
                    dy = position[j, 1] - yi
                    if dx * dx + dy * dy < radius2:
                        if count_only:
                            found += 1
                        else:
                            neighbours[write] = j
                            write += 1
        if count_only:
            offsets[i + 1] = found


@njit(parallel=True, cache=True)
def _candidate_counts(position, origin_x, origin_y, cell_x, cell_y, cells_x, cells_y, cell_start, counts):
    """counts[i + 1] = the particles in the 3 x 3 cells around particle i, itself included: an
    upper bound of its neighbours, read off the cell table without a distance (no period)."""
    n = position.shape[0]
    for i in prange(n):
        cx = _cell_x(position[i, 0], origin_x, cell_x, cells_x, 0.0)
        cy = min(max(int((position[i, 1] - origin_y) / cell_y), 0), cells_y - 1)
        total = 0
        for gy in range(max(cy - 1, 0), min(cy + 2, cells_y)):
            row = gy * cells_x
            total += cell_start[row + min(cx + 1, cells_x - 1) + 1] - cell_start[row + max(cx - 1, 0)]
        counts[i + 1] = total


@njit(parallel=True, cache=True)
def _scan_sorted(position, sorted_x, sorted_y, radius, origin_x, origin_y, cell_x, cell_y, cells_x, cells_y,
                 cell_start, order, slots, buffer, found, inner_radius, inner_buffer, inner_found):
    """The neighbours of each particle i into buffer[slots[i]:], their number into found[i] (no
    period). The cells of one row of the 3 x 3 block are consecutive in the cell-sorted
    coordinates sorted_x, sorted_y (cells numbered row by row, ``_bucket``), so each row is one
    contiguous run of candidates, read in the order ``_scan`` visits them: the same list.
    inner_radius > 0: those closer than it also into inner_buffer[slots[i]:], their number into
    inner_found[i] (the sub-list of ``within``, from the same distances)."""
    n = position.shape[0]
    radius2 = radius * radius
    inner2 = inner_radius * inner_radius
    with_inner = inner_radius > 0.0
    for i in prange(n):
        xi = position[i, 0]
        yi = position[i, 1]
        cx = _cell_x(xi, origin_x, cell_x, cells_x, 0.0)
        cy = min(max(int((yi - origin_y) / cell_y), 0), cells_y - 1)
        write = slots[i]
        inner_write = slots[i]
        for gy in range(max(cy - 1, 0), min(cy + 2, cells_y)):
            row = gy * cells_x
            for k in range(cell_start[row + max(cx - 1, 0)], cell_start[row + min(cx + 1, cells_x - 1) + 1]):
                dx = sorted_x[k] - xi
                dy = sorted_y[k] - yi
                r2 = dx * dx + dy * dy
                if r2 < radius2:
                    j = order[k]
                    if j != i:
                        buffer[write] = j
                        write += 1
                        if with_inner and r2 < inner2:
                            inner_buffer[inner_write] = j
                            inner_write += 1
        found[i + 1] = write - slots[i]
        if with_inner:
            inner_found[i + 1] = inner_write - slots[i]


@njit(parallel=True, cache=True)
def _gather_rows(slots, buffer, offsets, neighbours):
    for i in prange(offsets.shape[0] - 1):
        start = slots[i]
        for m in range(offsets[i + 1] - offsets[i]):
            neighbours[offsets[i] + m] = buffer[start + m]


def build(position: np.ndarray, radius: float, period: float = 0.0) -> NeighbourList:
    """All pairs closer than ``radius`` (m) among ``position`` (N, 2); with ``period`` > 0 (m) the
    domain is periodic in x and pairs are found across the seam (at least three cells of the
    radius must fit in the period, so that no pair is listed twice)."""
    return _build_lists(position, radius, period, 0.0)[0]


def build_with_sub_list(position: np.ndarray, radius: float, inner_radius: float,
                        period: float = 0.0) -> tuple[NeighbourList, NeighbourList]:
    """``build`` and ``within(list, inner_radius)`` of it (0 < inner_radius <= radius, m): the same
    two lists, both from the build's one distance pass where there is no period (the sub-list's
    own count and fill cost 0.75 ms per step of the 2 mm silo on two threads, with a rebuild
    every 3.3 steps)."""
    return _build_lists(position, radius, period, inner_radius)


def _build_lists(position, radius, period, inner_radius) -> tuple[NeighbourList, NeighbourList | None]:
    """``build``'s list and, for inner_radius > 0, its sub-list within inner_radius (else None)."""
    n = position.shape[0]
    if n == 0:
        empty = NeighbourList(np.zeros(1, np.int64), np.zeros(0, np.int32), radius, position.copy())
        return empty, (within(empty, inner_radius, period) if inner_radius > 0.0 else None)
    low = position.min(axis=0)
    high = position.max(axis=0)
    cell_y = radius * (1.0 + 1e-9)
    if period > 0.0:
        cells_x = int(period / radius + 1e-9)  # cells of at least the radius, up to round-off
        if cells_x < 3:
            raise ValueError(f"period {period:g} m holds fewer than 3 cells of the search radius {radius:g} m")
        cell_x, origin_x = period / cells_x, 0.0
    else:
        cells_x = int((high[0] - low[0]) / cell_y) + 1
        cell_x, origin_x = cell_y, low[0]
    cells_y = int((high[1] - low[1]) / cell_y) + 1
    if cells_x * cells_y > MAX_CELLS:
        raise MemoryError(f"neighbour grid of {cells_x} x {cells_y} cells: particles spread over "
                          f"{high[0] - low[0]:.3g} x {high[1] - low[1]:.3g} m")
    cell_start, order = _bucket(position, origin_x, low[1], cell_x, cell_y, cells_x, cells_y, period)
    if period == 0.0:
        return _build_sorted(position, radius, origin_x, low[1], cell_x, cell_y, cells_x, cells_y, cell_start,
                             order, inner_radius)
    offsets = np.zeros(n + 1, dtype=np.int64)
    dummy = np.zeros(0, dtype=np.int32)
    _scan(position, radius, origin_x, low[1], cell_x, cell_y, cells_x, cells_y, cell_start, order,
          offsets, dummy, True, period)
    np.cumsum(offsets, out=offsets)
    neighbours = np.empty(offsets[-1], dtype=np.int32)
    _scan(position, radius, origin_x, low[1], cell_x, cell_y, cells_x, cells_y, cell_start, order,
          offsets, neighbours, False, period)
    full = NeighbourList(offsets, neighbours, radius, position.copy())
    return full, (within(full, inner_radius, period) if inner_radius > 0.0 else None)


_SCRATCH = [np.empty(0, dtype=np.int32), np.empty(0, dtype=np.int32)]


def _scratch(size: int, which: int = 0) -> np.ndarray:
    """An int32 work array of at least ``size`` entries, kept from one build to the next: the
    candidate buffer is a few MB, and a fresh one costs its page faults at every rebuild (a
    third of a rebuild's time at 2 mm). Builds run one at a time (the solver's Python level).
    which: 0 the list's buffer, 1 the sub-list's (``build_with_sub_list``)."""
    if _SCRATCH[which].size < size:
        _SCRATCH[which] = np.empty(int(size * 1.25) + 1024, dtype=np.int32)
    return _SCRATCH[which]


def _build_sorted(position, radius, origin_x, origin_y, cell_x, cell_y, cells_x, cells_y, cell_start,
                  order, inner_radius=0.0) -> tuple[NeighbourList, NeighbourList | None]:
    """``build`` without a period: one distance pass over contiguous candidate runs into a buffer
    sized by the candidate counts, then the rows copied together (the list ``_scan`` gives, in
    its order, with one distance pass instead of two). inner_radius > 0: also the sub-list of
    the pairs closer than it, from the same pass (else None)."""
    n = position.shape[0]
    candidates = np.zeros(n + 1, dtype=np.int64)
    _candidate_counts(position, origin_x, origin_y, cell_x, cell_y, cells_x, cells_y, cell_start, candidates)
    slots = np.cumsum(candidates)
    buffer = _scratch(int(slots[-1]))
    with_inner = inner_radius > 0.0
    inner_buffer = _scratch(int(slots[-1]), 1) if with_inner else buffer[:0]
    sorted_x = np.ascontiguousarray(position[order, 0])
    sorted_y = np.ascontiguousarray(position[order, 1])
    found = np.zeros(n + 1, dtype=np.int64)
    inner_found = np.zeros(n + 1 if with_inner else 1, dtype=np.int64)
    _scan_sorted(position, sorted_x, sorted_y, radius, origin_x, origin_y, cell_x, cell_y, cells_x, cells_y,
                 cell_start, order, slots, buffer, found, inner_radius, inner_buffer, inner_found)
    reference = position.copy()
    offsets = np.cumsum(found)
    neighbours = np.empty(offsets[-1], dtype=np.int32)
    _gather_rows(slots, buffer, offsets, neighbours)
    full = NeighbourList(offsets, neighbours, radius, reference)
    if not with_inner:
        return full, None
    inner_offsets = np.cumsum(inner_found)
    inner_neighbours = np.empty(inner_offsets[-1], dtype=np.int32)
    _gather_rows(slots, inner_buffer, inner_offsets, inner_neighbours)
    return full, NeighbourList(inner_offsets, inner_neighbours, inner_radius, reference)


@njit(parallel=True, cache=True)
def max_displacement(position, reference_positions, start):
    """Largest |r_i - r_i(ref)| over particles i >= start (the moving ones), in m."""
    n = position.shape[0]
    best = np.zeros(n, dtype=np.float64)
    for i in prange(start, n):
        dx = position[i, 0] - reference_positions[i, 0]
        dy = position[i, 1] - reference_positions[i, 1]
        best[i] = dx * dx + dy * dy
    return np.sqrt(best.max()) if n > 0 else 0.0


@njit(parallel=True, cache=True)
def _count_kept(offsets, neighbours, keep, new_index, counts):
    """counts[new_index[i] + 1] = the entries j of kept row i with keep[j]."""
    for i in prange(offsets.shape[0] - 1):
        if not keep[i]:
            continue
        count = 0
        for k in range(offsets[i], offsets[i + 1]):
            if keep[neighbours[k]]:
                count += 1
        counts[new_index[i] + 1] = count


@njit(parallel=True, cache=True)
def _fill_kept(offsets, neighbours, keep, new_index, kept_offsets, kept_neighbours):
    for i in prange(offsets.shape[0] - 1):
        if not keep[i]:
            continue
        slot = kept_offsets[new_index[i]]
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            if keep[j]:
                kept_neighbours[slot] = new_index[j]
                slot += 1


def without(nl: NeighbourList, keep: np.ndarray) -> NeighbourList:
    """The list of the particles where ``keep`` (N,) bool is true, renumbered as
    ``wcmps.particles.remove`` renumbers them (the kept ones in their order).

    Why not a rebuild: the silo removes a particle at the orifice about every other step, and a
    rebuild (two scans of 3 x 3 cells per particle) costs several times this one pass over the
    list. Dropping particles only removes pairs, so the list stays a valid Verlet list for the
    same reference positions (also renumbered) and the same skin."""
    keep = np.ascontiguousarray(keep, dtype=np.bool_)
    new_index = np.cumsum(keep) - 1
    kept = int(new_index[-1]) + 1 if keep.size else 0
    counts = np.zeros(kept + 1, dtype=np.int64)
    _count_kept(nl.offsets, nl.neighbours, keep, new_index, counts)
    kept_offsets = np.cumsum(counts)
    kept_neighbours = np.empty(kept_offsets[-1], dtype=nl.neighbours.dtype)
    _fill_kept(nl.offsets, nl.neighbours, keep, new_index, kept_offsets, kept_neighbours)
    return NeighbourList(kept_offsets, kept_neighbours, nl.radius, np.ascontiguousarray(nl.reference_positions[keep]))


@njit(parallel=True, cache=True)
def _count_within(position, offsets, neighbours, radius, period, counts):
    """counts[i + 1] = the entries j of row i with |r_j - r_i| < radius."""
    limit = radius * radius
    for i in prange(offsets.shape[0] - 1):
        count = 0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            if dx * dx + dy * dy < limit:
                count += 1
        counts[i + 1] = count


@njit(parallel=True, cache=True)
def _fill_within(position, offsets, neighbours, radius, period, kept_offsets, kept_neighbours):
    limit = radius * radius
    for i in prange(offsets.shape[0] - 1):
        slot = kept_offsets[i]
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            if dx * dx + dy * dy < limit:
                kept_neighbours[slot] = j
                slot += 1


def within(nl: NeighbourList, radius: float, period: float = 0.0) -> NeighbourList:
    """The sub-list of the pairs of ``nl`` closer than ``radius`` (m, at most nl.radius) at its
    build positions (nl.reference_positions), each row in the order of nl's.

    It is a Verlet list of radius ``radius`` with nl's skin: every particle stays within half the
    skin of its reference position until nl is rebuilt, so a pair closer than radius - skin now
    was closer than radius then. Why: with the number density on a larger radius than the
    operators (numerics.density_radius_over_l0), the list searched for the larger one holds
    1.6 times the pairs the operators on re use (56.5 against 34.9 entries per row at 4.0 and
    3.1 l0), and each operator pass would test them all. Kept in nl's order, every sum an
    operator takes over it adds the same terms in the same order as over nl (the pairs it drops
    have W = 0 and are skipped there), so the results are bitwise those of nl."""
    position = nl.reference_positions
    n = nl.offsets.shape[0] - 1
    counts = np.zeros(n + 1, dtype=np.int64)
    _count_within(position, nl.offsets, nl.neighbours, radius, period, counts)
    kept_offsets = np.cumsum(counts)
    kept_neighbours = np.empty(kept_offsets[-1], dtype=nl.neighbours.dtype)
    _fill_within(position, nl.offsets, nl.neighbours, radius, period, kept_offsets, kept_neighbours)
    return NeighbourList(kept_offsets, kept_neighbours, radius, position)


@njit(parallel=True, cache=True)
def _count_nonzero(coefficient, offsets, start, stop, counts):
    for i in prange(start, stop):
        count = 0
        for k in range(offsets[i], offsets[i + 1]):
            if coefficient[k] != 0.0:
                count += 1
        counts[i + 1] = count


@njit(parallel=True, cache=True)
def _fill_compact(coefficient, offsets, neighbours, start, stop, compact_offsets, compact_neighbours,
                  compact_coefficient):
    for i in prange(start, stop):
        slot = compact_offsets[i]
        for k in range(offsets[i], offsets[i + 1]):
            if coefficient[k] != 0.0:
                compact_neighbours[slot] = neighbours[k]
                compact_coefficient[slot] = coefficient[k]
                slot += 1


def compact_pairs(coefficient: np.ndarray, offsets: np.ndarray, neighbours: np.ndarray,
                  start: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The entries of a per-pair array ``coefficient`` (along the CSR list) that are nonzero, as a
    CSR list of their own: (offsets (N+1,), neighbours, coefficient); rows below start are empty.

    The Verlet list carries a skin (pairs beyond re) and, for some operators, neighbours whose
    coupling goes elsewhere (the boundary ones of the implicit viscous solve, wcmps.viscous); a
    solver that applies an operator tens of times per step drops those entries once and saves
    their loads on every product."""
    n = offsets.shape[0] - 1
    counts = np.zeros(n + 1, dtype=np.int64)
    _count_nonzero(coefficient, offsets, start, n, counts)
    compact_offsets = np.cumsum(counts)
    compact_neighbours = np.empty(compact_offsets[-1], dtype=neighbours.dtype)
    compact_coefficient = np.empty(compact_offsets[-1])
    _fill_compact(coefficient, offsets, neighbours, start, n, compact_offsets, compact_neighbours,
                  compact_coefficient)
    return compact_offsets, compact_neighbours, compact_coefficient
