"""Branch-and-bound correlative scan matching over a max-pooled likelihood pyramid.

The exhaustive window search of :mod:`coopslam.kernels.correlative` scores every pose of the window; over
metres and tens of degrees (a loop closure) that is millions of poses. As in Olson's real-time
correlative scan matching and Hess et al.'s fast correlative matcher, a pyramid of max-pooled copies of
the likelihood grid bounds the best score of a whole block of translations from above at the cost of
scoring one: level d's cell (y, x) holds the grid's maximum over the 2^d x 2^d cells starting there, so
the mean of level-d values under a scan's endpoints is at least the score of every translation of that
block. A depth-first search splits only the blocks whose bound can still beat the best score found, and
returns exactly the optimum of the exhaustive search.

Scores are those of :func:`~coopslam.kernels.correlative.correlative_scores`: an endpoint's cell is taken
at the rotated pose with the centre's translation and then shifted by whole cells; cells off the grid
count 0. Translation offsets ``(dx, dy)`` are whole cells in ``[-half_x, half_x] x [-half_y, half_y]``,
headings are ``center[2] + thetas[t]``.

A search can also say whether its optimum has a rival (``rival_ratio`` > 0): a pose whose translation
lies more than ``sqrt(rival_r2)`` cells from the optimum's, at any heading, that scores at least
``rival_ratio`` times as much. A place that only looks like another has one. The search then keeps
every block whose bound reaches ``rival_ratio`` times the best score so far, not only those that can
beat it, and notes each leaf that reaches it: one search finds the optimum and its rival, where a
second search around the first peak would score its blocks again.

Ties are broken by one total order, the same in every search here, so that they agree exactly: the
highest score; then the smallest ``dx^2 + dy^2`` (the translation closest to the centre); then the lowest
heading index ``t``; then the lowest ``dy``; then the lowest ``dx``.

The pyramid: float64 (D + 1, H + P, W + P) with ``P = 2^D - 1``; ``stack[d, y + P, x + P]`` is the maximum
of the grid over rows ``y .. y + 2^d - 1`` and columns ``x .. x + 2^d - 1`` (off-grid cells 0), for
``y`` in ``[-P, H)``, ``x`` in ``[-P, W)``: a block that starts up to ``P`` cells before the grid's
lower-left corner still has its cell; anything further out is 0. Plain-NumPy twins are in
:mod:`coopslam.kernels.reference` (``pooled_grids_dense``, ``branch_bound_search_dense``,
``brute_force_search_dense``, ``angular_step_value``, ``heading_offsets_dense``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .correlative import correlative_scores

__all__ = ["pooled_grids", "branch_bound_search", "brute_force_search", "angular_step", "heading_offsets"]


@njit(cache=True, nogil=True)
def pooled_grids(grid, depth):
    """The max-pooled pyramid (see the module docstring) of a likelihood grid (H, W), values in [0, 1],
    for depths 0..``depth``: (depth + 1, H + P, W + P) of the grid's dtype (float64, or float32 for half
    the memory), P = 2^depth - 1.

    Level d is the maximum of two level d - 1 blocks 2^(d-1) apart, first along x then along y: two reads
    per cell and level, O(H W) per level."""
    h, w = grid.shape
    p = (1 << depth) - 1
    hp, wp = h + p, w + p
    out = np.zeros((depth + 1, hp, wp), dtype=grid.dtype)
    for y in range(h):
        for x in range(w):
            out[0, y + p, x + p] = grid[y, x]
    along_x = np.empty((hp, wp), dtype=grid.dtype)
    for d in range(1, depth + 1):
        half = 1 << (d - 1)
        prev = out[d - 1]
        for y in range(hp):
            for x in range(wp):
                v = prev[y, x]
                if x + half < wp and prev[y, x + half] > v:
                    v = prev[y, x + half]
                along_x[y, x] = v
        cur = out[d]
        for y in range(hp):
            for x in range(wp):
                v = along_x[y, x]
                if y + half < hp and along_x[y + half, x] > v:
                    v = along_x[y + half, x]
                cur[y, x] = v
    return out


@njit(cache=True, nogil=True)
def _endpoint_cells(origin, res, pts, center, thetas):
    """int64 (t, m, 2): the (x, y) cell of each endpoint at each heading, at the centre's translation
    (the same arithmetic as :func:`correlative_scores`, so the cells are the same)."""
    m = pts.shape[0]
    cells = np.empty((thetas.shape[0], m, 2), dtype=np.int64)
    for t in range(thetas.shape[0]):
        th = center[2] + thetas[t]
        c, s = np.cos(th), np.sin(th)
        for k in range(m):
            wx = center[0] + c * pts[k, 0] - s * pts[k, 1]
            wy = center[1] + s * pts[k, 0] + c * pts[k, 1]
            cells[t, k, 0] = int(np.floor((wx - origin[0]) / res))
            cells[t, k, 1] = int(np.floor((wy - origin[1]) / res))
    return cells


@njit(cache=True, nogil=True)
def _mean_under(level, p, cells, x0, y0):
    """Mean of ``level`` (one pyramid level) under the endpoint cells int64 (m, 2) shifted by (x0, y0);
    summed in endpoint order like :func:`correlative_scores` (off the array: 0), so on level 0 it is the
    very same float as the exhaustive score, and on level d it is not below it."""
    hp, wp = level.shape
    acc = 0.0
    for k in range(cells.shape[0]):
        yy = cells[k, 1] + y0 + p
        xx = cells[k, 0] + x0 + p
        if 0 <= yy < hp and 0 <= xx < wp:
            acc += level[yy, xx]
    return acc / cells.shape[0]


@njit(cache=True, nogil=True)
def _quarters_under(level, p, cells, x0, y0, half, out):
    """:func:`_mean_under` of the four blocks (x0, y0), (x0 + half, y0), (x0, y0 + half),
    (x0 + half, y0 + half) at once, into ``out`` (4,) in that order: one pass over the endpoints, each
    sum still in endpoint order, so each is the very float :func:`_mean_under` gives."""
    hp, wp = level.shape
    a00 = a10 = a01 = a11 = 0.0
    for k in range(cells.shape[0]):
        ya = cells[k, 1] + y0 + p
        xa = cells[k, 0] + x0 + p
        yb = ya + half
        xb = xa + half
        in_xa = 0 <= xa < wp
        in_xb = 0 <= xb < wp
        if 0 <= ya < hp:
            if in_xa:
                a00 += level[ya, xa]
            if in_xb:
                a10 += level[ya, xb]
        if 0 <= yb < hp:
            if in_xa:
                a01 += level[yb, xa]
            if in_xb:
                a11 += level[yb, xb]
    m = cells.shape[0]
    out[0] = a00 / m
    out[1] = a10 / m
    out[2] = a01 / m
    out[3] = a11 / m


@njit(cache=True, nogil=True)
def _nearest_sq(lo, hi):
    """The smallest v^2 over the integers v in [lo, hi]."""
    if lo <= 0 <= hi:
        return 0
    v = min(abs(lo), abs(hi))
    return v * v


@njit(cache=True, nogil=True)
def _may_win(bound, t, x0, y0, size, half_x, half_y, best, found, b_dist, b_t, b_x, b_y):
    """Whether a block of size x size translations (lowest offsets x0, y0; heading t) whose bound is
    ``bound`` can hold a candidate that beats the best so far in the tie order; for size 1 (a leaf,
    ``bound`` its score): whether it does."""
    if bound != best:
        return bound > best
    if not found:  # the best is min_score itself: reaching it is enough
        return True
    dist = _nearest_sq(x0, min(x0 + size - 1, half_x)) + _nearest_sq(y0, min(y0 + size - 1, half_y))
    if dist != b_dist:
        return dist < b_dist
    if t != b_t:
        return t < b_t
    if size > 1:
        return True
    return y0 < b_y or (y0 == b_y and x0 < b_x)


@njit(cache=True, nogil=True)
def _has_rival(rx, ry, rs, n, best, b_x, b_y, rival_ratio, rival_r2):
    """Whether one of the ``n`` noted leaves (offsets rx, ry; scores rs) scores at least ``rival_ratio``
    times ``best`` with its translation more than sqrt(``rival_r2``) cells from (b_x, b_y)."""
    bar = rival_ratio * best
    for k in range(n):
        if rs[k] >= bar and (rx[k] - b_x) ** 2 + (ry[k] - b_y) ** 2 > rival_r2:
            return True
    return False


@njit(cache=True, nogil=True)
def branch_bound_search(stack, origin, res, pts, center, half_x, half_y, thetas, min_score, rival_ratio=0.0,
                        rival_r2=0):
    """The best pose of the window by depth-first branch and bound on the pyramid ``stack`` of
    :func:`pooled_grids` (its depth D = ``stack.shape[0] - 1``).

    stack: float64 (D + 1, H + P, W + P); origin: float64 (2,), the world (x, y) of the base grid's cell
    (0, 0) lower-left corner; res: metres per cell; pts: float64 (m, 2) endpoints in the base frame;
    center: float64 (3,); half_x, half_y: half widths of the window in whole cells; thetas: float64 (t,)
    heading offsets; min_score: a candidate must score at least this; rival_ratio, rival_r2: the rival
    looked for (module docstring; ``rival_ratio`` 0: none).

    Root blocks of 2^D x 2^D translations tile the window for every heading; each is scored on level D,
    all are sorted by bound (highest first, stable) and searched in that order. A block whose bound
    cannot beat the best so far (lower; or equal and unable to win the tie, see the module docstring),
    nor reach ``rival_ratio`` times its score, is dropped; otherwise its four sub-blocks (those starting
    inside the window) are scored one level down and searched best first.

    Returns (pose float64 (3,), score, nodes, rival): the exhaustive search's optimum (see
    :func:`brute_force_search`) and its score, how many blocks and leaves were scored, and whether the
    optimum has a rival. No candidate reaches ``min_score`` (or no endpoints, no headings): pose all
    NaN, score -inf, no rival."""
    pose = np.full(3, np.nan)
    m, nt = pts.shape[0], thetas.shape[0]
    if m == 0 or nt == 0 or half_x < 0 or half_y < 0:
        return pose, -np.inf, 0, False
    depth = stack.shape[0] - 1
    p = (1 << depth) - 1
    cells = _endpoint_cells(origin, res, pts, center, thetas)
    size = 1 << depth
    nx = (2 * half_x) // size + 1
    ny = (2 * half_y) // size + 1
    n_roots = nt * ny * nx
    root_bound = np.empty(n_roots)
    root_t = np.empty(n_roots, dtype=np.int64)
    root_x = np.empty(n_roots, dtype=np.int64)
    root_y = np.empty(n_roots, dtype=np.int64)
    r = 0
    for t in range(nt):
        for j in range(ny):
            for i in range(nx):
                x0 = -half_x + i * size
                y0 = -half_y + j * size
                root_bound[r] = _mean_under(stack[depth], p, cells[t], x0, y0)
                root_t[r], root_x[r], root_y[r] = t, x0, y0
                r += 1
    order = np.argsort(-root_bound, kind="mergesort")
    nodes = n_roots
    # the depth-first stack: every root, then at most 4 children per level on the path
    cap = n_roots + 4 * (depth + 1)
    st_t = np.empty(cap, dtype=np.int64)
    st_x = np.empty(cap, dtype=np.int64)
    st_y = np.empty(cap, dtype=np.int64)
    st_d = np.empty(cap, dtype=np.int64)
    st_b = np.empty(cap)
    top = 0
    for q in range(n_roots - 1, -1, -1):  # pushed in reverse: the highest bound is popped first
        r = order[q]
        st_t[top], st_x[top], st_y[top], st_d[top], st_b[top] = root_t[r], root_x[r], root_y[r], depth, root_bound[r]
        top += 1
    best, found = min_score, False
    b_dist, b_t, b_x, b_y = 0, 0, 0, 0
    rivals = rival_ratio > 0.0
    n_noted = 0  # the leaves that reached rival_ratio times the best when scored: offsets and scores
    rx = np.empty(64 if rivals else 0, dtype=np.int64)
    ry = np.empty_like(rx)
    rs = np.empty(rx.shape[0])
    ch_b = np.empty(4)
    ch_x = np.empty(4, dtype=np.int64)
    ch_y = np.empty(4, dtype=np.int64)
    quarter = np.empty(4)
    while top > 0:
        top -= 1
        t, x0, y0, d, bound = st_t[top], st_x[top], st_y[top], st_d[top], st_b[top]
        wins = _may_win(bound, t, x0, y0, 1 << d, half_x, half_y, best, found, b_dist, b_t, b_x, b_y)
        if not wins and not (rivals and bound >= rival_ratio * best):
            continue
        if d == 0:
            if wins:
                best, found = bound, True
                b_dist, b_t, b_x, b_y = x0 * x0 + y0 * y0, t, x0, y0
            if rivals and bound >= rival_ratio * best:
                if n_noted == rx.shape[0]:
                    rx = np.concatenate((rx, np.empty_like(rx)))
                    ry = np.concatenate((ry, np.empty_like(ry)))
                    rs = np.concatenate((rs, np.empty_like(rs)))
                rx[n_noted], ry[n_noted], rs[n_noted] = x0, y0, bound
                n_noted += 1
            continue
        cs = 1 << (d - 1)
        n = 0
        _quarters_under(stack[d - 1], p, cells[t], x0, y0, cs, quarter)
        for a in range(2):
            for b in range(2):
                cx0, cy0 = x0 + b * cs, y0 + a * cs
                if cx0 > half_x or cy0 > half_y:
                    continue
                v = quarter[2 * a + b]
                # insertion sort, highest bound first, stable
                k = n
                while k > 0 and ch_b[k - 1] < v:
                    ch_b[k], ch_x[k], ch_y[k] = ch_b[k - 1], ch_x[k - 1], ch_y[k - 1]
                    k -= 1
                ch_b[k], ch_x[k], ch_y[k] = v, cx0, cy0
                n += 1
        nodes += n
        for k in range(n - 1, -1, -1):
            st_t[top], st_x[top], st_y[top], st_d[top], st_b[top] = t, ch_x[k], ch_y[k], d - 1, ch_b[k]
            top += 1
    if not found:
        return pose, -np.inf, nodes, False
    rival = rivals and _has_rival(rx, ry, rs, n_noted, best, b_x, b_y, rival_ratio, rival_r2)
    return _window_pose(center, res, thetas, b_x, b_y, b_t), best, nodes, rival


@njit(cache=True, nogil=True, inline="always")
def _window_pose(center, res, thetas, dx, dy, t):
    """The pose of a window's candidate: ``dx``, ``dy`` cells and heading ``thetas[t]`` from ``center``."""
    return np.array([center[0] + dx * res, center[1] + dy * res, center[2] + thetas[t]])


@njit(cache=True, nogil=True)
def brute_force_search(grid, origin, res, pts, center, half_x, half_y, thetas, min_score, rival_ratio=0.0,
                       rival_r2=0):
    """The reference for :func:`branch_bound_search`: every candidate of the window scored by
    :func:`correlative_scores` on the grid float64 (H, W), the best taken in the tie order of the module
    docstring, then every candidate checked for a rival. Same arguments (the grid instead of its
    pyramid) and returns (pose float64 (3,), score, nodes = the number of candidates, rival); none
    reaching ``min_score``: pose all NaN, score -inf, no rival."""
    pose = np.full(3, np.nan)
    m, nt = pts.shape[0], thetas.shape[0]
    if m == 0 or nt == 0 or half_x < 0 or half_y < 0:
        return pose, -np.inf, 0, False
    half = max(half_x, half_y)
    sc = correlative_scores(grid, origin, res, pts, center, half, thetas)
    best, found = min_score, False
    b_dist, b_t, b_x, b_y = 0, 0, 0, 0
    for t in range(nt):  # t, dy, dx ascending: on a tie the first one kept is the earliest of the order
        for dy in range(-half_y, half_y + 1):
            for dx in range(-half_x, half_x + 1):
                v = sc[t, dy + half, dx + half]
                dist = dx * dx + dy * dy
                if v > best or (v == best and (not found or dist < b_dist)):
                    best, found = v, True
                    b_dist, b_t, b_x, b_y = dist, t, dx, dy
    nodes = nt * (2 * half_x + 1) * (2 * half_y + 1)
    if not found:
        return pose, -np.inf, nodes, False
    rival = False
    if rival_ratio > 0.0:
        for t in range(nt):
            for dy in range(-half_y, half_y + 1):
                for dx in range(-half_x, half_x + 1):
                    if sc[t, dy + half, dx + half] >= rival_ratio * best and (dx - b_x) ** 2 + (dy - b_y) ** 2 > rival_r2:
                        rival = True
    return _window_pose(center, res, thetas, b_x, b_y, b_t), best, nodes, rival


@njit(cache=True, nogil=True)
def angular_step(max_range, res):
    """The heading step (rad) that moves an endpoint ``max_range`` metres from the base by one cell of
    ``res`` metres (the chord): acos(1 - res^2 / (2 r^2)); pi for r at most res / 2."""
    if max_range <= 0.5 * res:
        return np.pi
    return np.arccos(1.0 - res * res / (2.0 * max_range * max_range))


@njit(cache=True, nogil=True)
def heading_offsets(window, step):
    """Heading offsets float64 (2 n + 1,) evenly over [-window, window], n = ceil(window / step): the
    ends are the window's and the spacing is at most ``step``; window 0: the single offset 0."""
    if window <= 0.0 or step <= 0.0:
        return np.zeros(1)
    n = int(np.ceil(window / step - 1e-9))
    n = max(n, 1)
    out = np.empty(2 * n + 1)
    for i in range(2 * n + 1):
        out[i] = (i - n) * (window / n)
    return out
