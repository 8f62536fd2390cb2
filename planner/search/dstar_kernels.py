"""The numba kernels of D* Lite (``planner.search.dstar_lite``): the binary heap with a
position index per cell, the move costs and heuristic, the vertex updates, the search,
the cost changes and path extraction, over the arrays ``DStarLite`` owns (see its module
doc for the move model)."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_SQRT2 = math.sqrt(2.0)
_INF = np.inf


@nb.njit(cache=True, inline="always")
def _key_less(a1: float, a2: float, b1: float, b2: float) -> bool:
    return a1 < b1 or (a1 == b1 and a2 < b2)


@nb.njit(cache=True)
def _swap(hk1, hk2, hcell, hpos, i, j):
    hk1[i], hk1[j] = hk1[j], hk1[i]
    hk2[i], hk2[j] = hk2[j], hk2[i]
    ci = hcell[i]
    cj = hcell[j]
    hcell[i] = cj
    hcell[j] = ci
    hpos[cj] = i
    hpos[ci] = j


@nb.njit(cache=True)
def _sift_up(hk1, hk2, hcell, hpos, i):
    while i > 0:
        p = (i - 1) >> 1
        if _key_less(hk1[i], hk2[i], hk1[p], hk2[p]):
            _swap(hk1, hk2, hcell, hpos, i, p)
            i = p
        else:
            break


@nb.njit(cache=True)
def _sift_down(hk1, hk2, hcell, hpos, i, n):
    while True:
        left = 2 * i + 1
        if left >= n:
            break
        m = left
        right = left + 1
        if right < n and _key_less(hk1[right], hk2[right], hk1[left], hk2[left]):
            m = right
        if _key_less(hk1[m], hk2[m], hk1[i], hk2[i]):
            _swap(hk1, hk2, hcell, hpos, i, m)
            i = m
        else:
            break


@nb.njit(cache=True)
def _heap_insert(hk1, hk2, hcell, hpos, hsize, cell, k1, k2):
    i = hsize[0]
    hsize[0] = i + 1
    hk1[i] = k1
    hk2[i] = k2
    hcell[i] = cell
    hpos[cell] = i
    _sift_up(hk1, hk2, hcell, hpos, i)


@nb.njit(cache=True)
def _heap_update(hk1, hk2, hcell, hpos, hsize, cell, k1, k2):
    i = hpos[cell]
    up = _key_less(k1, k2, hk1[i], hk2[i])
    hk1[i] = k1
    hk2[i] = k2
    if up:
        _sift_up(hk1, hk2, hcell, hpos, i)
    else:
        _sift_down(hk1, hk2, hcell, hpos, i, hsize[0])


@nb.njit(cache=True)
def _heap_remove(hk1, hk2, hcell, hpos, hsize, cell):
    i = hpos[cell]
    last = hsize[0] - 1
    if i != last:
        _swap(hk1, hk2, hcell, hpos, i, last)
    hsize[0] = last
    hpos[cell] = -1
    if i != last:
        # The element moved into slot i may belong either above or below it.
        moved = hcell[i]
        _sift_up(hk1, hk2, hcell, hpos, i)
        _sift_down(hk1, hk2, hcell, hpos, hpos[moved], last)


@nb.njit(cache=True, inline="always")
def _h(a, b, cols, hscale):
    """Octile distance between flat cells a and b, times mpp * least cost (metres)."""
    dr = abs(a // cols - b // cols)
    dc = abs(a % cols - b % cols)
    if dr > dc:
        return hscale * (dr + (_SQRT2 - 1.0) * dc)
    return hscale * (dc + (_SQRT2 - 1.0) * dr)


@nb.njit(cache=True)
def _edge(cost, rows, cols, mpp, r, c, k, dr, dc):
    """Cost (m) of moving from (r, c) by neighbour offset k; inf if off-grid or blocked."""
    nr = r + dr[k]
    nc = c + dc[k]
    if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
        return _INF
    ca = cost[r * cols + c]
    cb = cost[nr * cols + nc]
    if ca == _INF or cb == _INF:
        return _INF
    if k < 4:
        return mpp * 1.0 * (ca + cb) / 2.0
    # No corner cutting: both orthogonal cells of the diagonal must be passable.
    if cost[nr * cols + c] == _INF or cost[r * cols + nc] == _INF:
        return _INF
    return mpp * _SQRT2 * (ca + cb) / 2.0


@nb.njit(cache=True)
def _best_rhs(cost, g, rows, cols, mpp, u, dr, dc):
    """min over successors s' of c(u, s') + g(s')."""
    r = u // cols
    c = u % cols
    best = _INF
    for k in range(8):
        e = _edge(cost, rows, cols, mpp, r, c, k, dr, dc)
        if e < _INF:
            v = e + g[(r + dr[k]) * cols + c + dc[k]]
            if v < best:
                best = v
    return best


@nb.njit(cache=True)
def _update_vertex(g, rhs, hk1, hk2, hcell, hpos, hsize, u, start, cols, hscale, km):
    if g[u] != rhs[u]:
        m = min(g[u], rhs[u])
        k1 = m + _h(start, u, cols, hscale) + km
        if hpos[u] >= 0:
            _heap_update(hk1, hk2, hcell, hpos, hsize, u, k1, m)
        else:
            _heap_insert(hk1, hk2, hcell, hpos, hsize, u, k1, m)
    elif hpos[u] >= 0:
        _heap_remove(hk1, hk2, hcell, hpos, hsize, u)


@nb.njit(cache=True)
def _compute_shortest_path(cost, g, rhs, hk1, hk2, hcell, hpos, hsize, rows, cols, mpp,
                           start, goal, hscale, km, dr, dc):
    """ComputeShortestPath of the optimised D* Lite; returns the number of expansions."""
    expanded = 0
    while hsize[0] > 0:
        m_s = min(g[start], rhs[start])
        ks1 = m_s + _h(start, start, cols, hscale) + km
        if not (_key_less(hk1[0], hk2[0], ks1, m_s) or rhs[start] > g[start]):
            break
        u = hcell[0]
        ko1 = hk1[0]
        ko2 = hk2[0]
        m_u = min(g[u], rhs[u])
        kn1 = m_u + _h(start, u, cols, hscale) + km
        ur = u // cols
        uc = u % cols
        if _key_less(ko1, ko2, kn1, m_u):
            # Key was computed for an earlier start: requeue with the current one.
            _heap_update(hk1, hk2, hcell, hpos, hsize, u, kn1, m_u)
        elif g[u] > rhs[u]:
            # Overconsistent: settle g and relax predecessors (the graph is undirected).
            expanded += 1
            g[u] = rhs[u]
            _heap_remove(hk1, hk2, hcell, hpos, hsize, u)
            for k in range(8):
                e = _edge(cost, rows, cols, mpp, ur, uc, k, dr, dc)
                if e < _INF:
                    s = (ur + dr[k]) * cols + uc + dc[k]
                    v = e + g[u]
                    # Only a lowered rhs can change s's status or key; a stale key of an
                    # unchanged s stays a valid lower bound, so skip the heap work.
                    if s != goal and v < rhs[s]:
                        rhs[s] = v
                        _update_vertex(g, rhs, hk1, hk2, hcell, hpos, hsize, s, start, cols,
                                       hscale, km)
        else:
            # Underconsistent: raise g to inf; predecessors that relied on u look again.
            expanded += 1
            g_old = g[u]
            g[u] = _INF
            for k in range(9):
                if k < 8:
                    e = _edge(cost, rows, cols, mpp, ur, uc, k, dr, dc)
                    if e == _INF:
                        continue
                    s = (ur + dr[k]) * cols + uc + dc[k]
                    # Exact equality is sound: rhs[s] was computed by this same expression.
                    relied = rhs[s] == e + g_old
                else:
                    s = u
                    relied = True
                if relied and s != goal:
                    rhs[s] = _best_rhs(cost, g, rows, cols, mpp, s, dr, dc)
                _update_vertex(g, rhs, hk1, hk2, hcell, hpos, hsize, s, start, cols,
                               hscale, km)
    return expanded


@nb.njit(cache=True)
def _apply_changes(cost, g, rhs, hk1, hk2, hcell, hpos, hsize, rows, cols, mpp, start, goal,
                   hscale, km, cells, new_costs, dr, dc):
    """Set cell costs and repair rhs of every vertex with a changed outgoing edge.

    A changed cell alters its own edges and, through the corner-cutting rule, the diagonals
    between its orthogonal neighbours; all those edges have endpoints in the cell's 3 x 3
    block, so recomputing rhs there restores the invariant. Returns the number of cells whose
    cost actually changed.
    """
    changed = 0
    for i in range(cells.shape[0]):
        u = cells[i]
        if cost[u] == new_costs[i]:
            continue
        cost[u] = new_costs[i]
        changed += 1
    if changed == 0:
        return 0
    for i in range(cells.shape[0]):
        u = cells[i]
        ur = u // cols
        uc = u % cols
        for dy in range(-1, 2):
            for dx in range(-1, 2):
                nr = ur + dy
                nc = uc + dx
                if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
                    continue
                s = nr * cols + nc
                if s != goal:
                    rhs[s] = _best_rhs(cost, g, rows, cols, mpp, s, dr, dc)
                _update_vertex(g, rhs, hk1, hk2, hcell, hpos, hsize, s, start, cols,
                               hscale, km)
    return changed


@nb.njit(cache=True)
def _extract_path(cost, g, rows, cols, mpp, start, goal, dr, dc, out):
    """Greedy descent of c + g from start; writes flat cells to out, returns count or -1."""
    u = start
    n = 0
    out[n] = u
    n += 1
    while u != goal:
        if n >= out.shape[0]:
            return -1
        r = u // cols
        c = u % cols
        best = _INF
        nxt = -1
        for k in range(8):
            e = _edge(cost, rows, cols, mpp, r, c, k, dr, dc)
            if e < _INF:
                s = (r + dr[k]) * cols + c + dc[k]
                v = e + g[s]
                if v < best:
                    best = v
                    nxt = s
        if nxt < 0:
            return -1
        u = nxt
        out[n] = u
        n += 1
    return n


# ---------------------------------------------------------------------------------------------
