"""Contact among many vehicles: a spatial grid instead of all pairs, and rigid groups.

Vehicles ``i`` and ``j`` touch when ``|r_i - r_j| <= R_vi + R_vj``. The engine
watches one event function for all pairs, the smallest gap (:func:`min_gap`):
it is found on a uniform grid of cells at least as wide as the largest contact
distance, so only vehicles in the same or adjacent cells are compared (O(N)
per evaluation instead of O(N^2)). Pairs in the same rigid group are skipped.

Rigid groups implement ``contact = "cohere"`` (docs/many-vehicles.md): the
members of a group move with the rigid motion (translation of the centroid and
rotation about it) that is closest, in the least-squares sense, to the
velocities the members would have alone (:func:`rigid_groups`). For a pair this
keeps the distance of the centres fixed and leaves everything else free.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .layout import NP, RADIUS

ALL_PAIRS_MAX = 64        # up to this many vehicles the gaps are compared pair by pair
TOUCH_TOLERANCE = 1e-9    # m: pairs closer than this after a located contact touch


@nb.njit(cache=True)
def _grid(xs, ys, cell):
    """Counting sort of points into square cells of side >= cell.

    Returns ``(cell, x0, y0, nx, ny, start, order)``: the points of cell
    ``(ix, iy)`` are ``order[start[k]:start[k + 1]]`` with ``k = ix * ny + iy``.
    The cell grows if the box would need more than ``4 N + 16`` cells.
    """
    n = xs.size
    x0, x1, y0, y1 = xs.min(), xs.max(), ys.min(), ys.max()
    while True:
        nx = int((x1 - x0) / cell) + 1
        ny = int((y1 - y0) / cell) + 1
        if nx * ny <= 4 * n + 16:
            break
        cell *= 2.0
    count = np.zeros(nx * ny + 1, np.int64)
    key = np.empty(n, np.int64)
    for i in range(n):
        k = int((xs[i] - x0) / cell) * ny + int((ys[i] - y0) / cell)
        key[i] = k
        count[k + 1] += 1
    for k in range(nx * ny):
        count[k + 1] += count[k]
    fill = count[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        order[fill[key[i]]] = i
        fill[key[i]] += 1
    return cell, x0, y0, nx, ny, count, order


@nb.njit(cache=True)
def _positions(y):
    n = y.shape[0] // 3
    xs = np.empty(n)
    ys = np.empty(n)
    for i in range(n):
        xs[i], ys[i] = y[3 * i], y[3 * i + 1]
    return xs, ys


@nb.njit(cache=True)
def _radii(run, n):
    a = np.empty(n)
    for i in range(n):
        a[i] = run[NP * i + RADIUS]
    return a


@nb.njit(cache=True)
def _scan(xs, ys, a, groups, limit, collect):
    """Smallest gap over pairs that are not in one group (capped at a positive
    value when a grid is used), and, if ``collect``, the pairs with gap <= limit.
    """
    n = xs.size
    best = math.inf
    pi = np.empty(0, np.int64)
    pj = np.empty(0, np.int64)
    found_i = []
    found_j = []
    if n < 2:
        return best, pi, pj
    if n <= ALL_PAIRS_MAX:
        for i in range(n):
            for j in range(i + 1, n):
                if groups[i] >= 0 and groups[i] == groups[j]:
                    continue
                gap = math.hypot(xs[i] - xs[j], ys[i] - ys[j]) - (a[i] + a[j])
                best = min(best, gap)
                if collect and gap <= limit:
                    found_i.append(i)
                    found_j.append(j)
    else:
        cell0 = 2.0 * a.max()
        if collect:
            cell0 = max(cell0, 2.0 * a.max() + limit)
        cell, x0, y0, nx, ny, start, order = _grid(xs, ys, cell0)
        best = cell  # any pair not compared is at least this far apart (gap > 0)
        for ix in range(nx):
            for iy in range(ny):
                k = ix * ny + iy
                for u in range(start[k], start[k + 1]):
                    i = order[u]
                    for dx in range(-1, 2):
                        jx = ix + dx
                        if jx < 0 or jx >= nx:
                            continue
                        for dy in range(-1, 2):
                            jy = iy + dy
                            if jy < 0 or jy >= ny:
                                continue
                            kk = jx * ny + jy
                            for v in range(start[kk], start[kk + 1]):
                                j = order[v]
                                if j <= i or (groups[i] >= 0 and groups[i] == groups[j]):
                                    continue
                                gap = math.hypot(xs[i] - xs[j], ys[i] - ys[j]) - (a[i] + a[j])
                                best = min(best, gap)
                                if collect and gap <= limit:
                                    found_i.append(i)
                                    found_j.append(j)
    if collect and len(found_i) > 0:
        pi = np.array(found_i)
        pj = np.array(found_j)
    return best, pi, pj


@nb.njit(cache=True)
def min_gap(y, run, groups):
    """The contact event: the smallest gap |r_i - r_j| - (R_vi + R_vj) (m) over
    pairs not in one rigid group. Its sign is exact; above a few vehicle radii
    it is capped (pairs farther apart are not compared)."""
    n = y.shape[0] // 3
    xs, ys = _positions(y)
    best, _, _ = _scan(xs, ys, _radii(run, n), groups, 0.0, False)
    return best


@nb.njit(cache=True)
def touching_pairs(positions, radii, groups, limit):
    """Pairs (i < j, not in one group) whose gap is <= limit (m): two arrays."""
    _, pi, pj = _scan(np.ascontiguousarray(positions[:, 0]), np.ascontiguousarray(positions[:, 1]),
                      radii, groups, limit, True)
    return pi, pj


def overlapping(positions, radii):
    """The overlapping pairs of a start (gap < 0), found on the grid: (i, j) arrays."""
    positions = np.ascontiguousarray(positions, dtype=float).reshape(-1, 2)
    radii = np.ascontiguousarray(radii, dtype=float)
    groups = np.full(len(radii), -1, np.int64)
    pi, pj = touching_pairs(positions, radii, groups, -1e-15)
    return pi, pj


def check_no_overlap(positions, radii):
    """Raise ValueError naming the first pair of vehicles that overlap."""
    pi, pj = overlapping(positions, radii)
    if pi.size:
        k = int(np.argmin(pi * len(radii) + pj))
        i, j = int(pi[k]), int(pj[k])
        d = math.dist(positions[i], positions[j])
        raise ValueError(
            f"positions[{i}] and positions[{j}] = {list(map(float, positions[i]))}, "
            f"{list(map(float, positions[j]))} are not allowed: the vehicles overlap at the start "
            f"(distance {d:.6g} m < radii sum {radii[i] + radii[j]:.6g} m)")


@nb.njit(cache=True)
def rigid_groups(y, dydt, groups, n_groups):
    """Replace the velocities of the members of every rigid group by the
    group's rigid motion (cohesion; docs/many-vehicles.md).

    With the members' free velocities ``w_i`` (what ``dydt`` holds), centroid
    ``c`` and offsets ``d_i = r_i - c``, the group moves with
    ``V = mean(w_i)`` and rotates at ``omega = sum d_i x (w_i - V) / sum |d_i|^2``:
    the least-squares rigid fit, i.e. force and torque balance for members with
    equal drag pushed by their own drives. For two members this keeps the
    distance fixed and removes only the relative velocity along the line of
    centres. Headings (``dydt[3 i + 2]``) are left as they are.
    """
    if n_groups == 0:
        return
    n = y.shape[0] // 3
    cnt = np.zeros(n_groups)
    cx = np.zeros(n_groups)
    cy = np.zeros(n_groups)
    vx = np.zeros(n_groups)
    vy = np.zeros(n_groups)
    for i in range(n):
        g = groups[i]
        if g >= 0:
            cnt[g] += 1.0
            cx[g] += y[3 * i]
            cy[g] += y[3 * i + 1]
            vx[g] += dydt[3 * i]
            vy[g] += dydt[3 * i + 1]
    for g in range(n_groups):
        cx[g] /= cnt[g]
        cy[g] /= cnt[g]
        vx[g] /= cnt[g]
        vy[g] /= cnt[g]
    torque = np.zeros(n_groups)
    inertia = np.zeros(n_groups)
    for i in range(n):
        g = groups[i]
        if g >= 0:
            dx, dy = y[3 * i] - cx[g], y[3 * i + 1] - cy[g]
            torque[g] += dx * (dydt[3 * i + 1] - vy[g]) - dy * (dydt[3 * i] - vx[g])
            inertia[g] += dx * dx + dy * dy
    for i in range(n):
        g = groups[i]
        if g >= 0:
            omega = torque[g] / inertia[g] if inertia[g] > 0.0 else 0.0
            dx, dy = y[3 * i] - cx[g], y[3 * i + 1] - cy[g]
            dydt[3 * i] = vx[g] - omega * dy
            dydt[3 * i + 1] = vy[g] + omega * dx


def merged_groups(groups, pairs):
    """Group labels after joining each pair (i, j): labels 0..K-1 for groups of
    two or more, -1 for single vehicles. Returns (labels, K)."""
    n = len(groups)
    parent = np.arange(n)

    def root(k):
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    members: dict[int, int] = {}
    for k, g in enumerate(groups):
        if g >= 0:
            if g in members:
                parent[root(k)] = root(members[g])
            else:
                members[g] = k
    for i, j in pairs:
        ri, rj = root(int(i)), root(int(j))
        if ri != rj:
            parent[ri] = rj
    roots = np.array([root(k) for k in range(n)])
    labels = np.full(n, -1, np.int64)
    sizes = np.bincount(roots, minlength=n)
    next_label = 0
    seen: dict[int, int] = {}
    for k in range(n):
        if sizes[roots[k]] >= 2:
            if roots[k] not in seen:
                seen[roots[k]] = next_label
                next_label += 1
            labels[k] = seen[roots[k]]
    return labels, next_label
