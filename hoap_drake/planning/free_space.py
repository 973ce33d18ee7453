"""The free space of the COM in the plane (thesis 6.4.1).

A disc of radius R = robot radius + safety margin must keep clear of every obstacle's
footprint (an oriented rectangle) and stay inside the room. `FreeSpace` answers exactly and
fast: ``clearance(P)`` (exact distance, negative inside an obstacle or outside the room,
vectorised), ``point_free(q)`` and ``segment_free(a, b)`` (a grid of exact clearances for
bounds, the exact test only near the boundary).

Derivations and findings: docs/chapter6.md#free-space
"""

import math

import numpy as np

from hoap_drake.errors import DataError


class FreeSpace:
    """The COM's free space (docs/chapter6.md#free-space).

    Args:
      footprints: list of (name, centre (2,), yaw, half sizes (2,)) of the obstacles' rectangles.
      bounds: the room's interior (x_min, x_max, y_min, y_max), m.
      radius: R, the disc's radius (robot radius + margin), m.
      resolution: the clearance grid's cell size, m.
    """

    def __init__(self, footprints, bounds, radius: float, resolution: float = 0.01):
        if not radius > 0:
            raise DataError(f"free space: the robot's radius plus margin must be > 0 m, got {radius}")
        if bounds is None:
            raise DataError("free space: the environment has no room bounds; give them in the "
                            "environment file (<bounds>) or the pipeline's room_bounds")
        self.bounds = tuple(float(b) for b in bounds)
        self.radius = float(radius)
        self.names = [f[0] for f in footprints]
        self.centres = np.array([f[1] for f in footprints], dtype=float).reshape(-1, 2)
        yaws = np.array([f[2] for f in footprints], dtype=float)
        self.cos, self.sin = np.cos(yaws), np.sin(yaws)
        self.half = np.array([f[3] for f in footprints], dtype=float).reshape(-1, 2)
        # Plain Python copies for the scalar exact tests (faster than numpy for a few boxes).
        self._centres = self.centres.tolist()
        self._cos, self._sin = self.cos.tolist(), self.sin.tolist()
        self._half = self.half.tolist()
        self._circum = np.hypot(self.half[:, 0], self.half[:, 1]).tolist()
        x0, x1, y0, y1 = self.bounds
        self.res = float(resolution)
        self.nx = max(1, int(math.ceil((x1 - x0) / self.res)))
        self.ny = max(1, int(math.ceil((y1 - y0) / self.res)))
        xs = x0 + (np.arange(self.nx) + 0.5) * self.res
        ys = y0 + (np.arange(self.ny) + 0.5) * self.res
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        self.grid = self.clearance(np.column_stack([X.ravel(), Y.ravel()])).reshape(self.nx, self.ny)
        self.exact_point_checks = 0
        self.exact_segment_checks = 0

    # ------------------------------------------------------------------ exact distances

    def obstacle_distances(self, P) -> np.ndarray:
        """Signed distance from points (N x 2) to each obstacle footprint (N x K)."""
        P = np.asarray(P, dtype=float).reshape(-1, 2)
        d = P[:, None, :] - self.centres[None]
        u = d[..., 0] * self.cos + d[..., 1] * self.sin
        v = -d[..., 0] * self.sin + d[..., 1] * self.cos
        qx, qy = np.abs(u) - self.half[:, 0], np.abs(v) - self.half[:, 1]
        outside = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0))
        return outside + np.minimum(np.maximum(qx, qy), 0)

    def wall_distances(self, P) -> np.ndarray:
        """Distance from points (N x 2) to the nearest wall (negative outside the room)."""
        P = np.asarray(P, dtype=float).reshape(-1, 2)
        x0, x1, y0, y1 = self.bounds
        return np.minimum.reduce([P[:, 0] - x0, x1 - P[:, 0], P[:, 1] - y0, y1 - P[:, 1]])

    def clearance(self, P) -> np.ndarray:
        """Distance from points (N x 2) to the nearest obstacle or wall, m."""
        walls = self.wall_distances(P)
        if len(self.centres) == 0:
            return walls
        return np.minimum(walls, self.obstacle_distances(P).min(axis=1))

    def nearest(self, q) -> tuple[str, float]:
        """(what is nearest to q: an obstacle's name or 'the wall at ...', its distance)."""
        q = np.asarray(q, dtype=float).reshape(1, 2)
        best = ("", math.inf)
        if len(self.centres):
            d = self.obstacle_distances(q)[0]
            k = int(np.argmin(d))
            best = (self.names[k], float(d[k]))
        x0, x1, y0, y1 = self.bounds
        for name, value in ((f"the wall at x = {x0:g}", q[0, 0] - x0),
                            (f"the wall at x = {x1:g}", x1 - q[0, 0]),
                            (f"the wall at y = {y0:g}", q[0, 1] - y0),
                            (f"the wall at y = {y1:g}", y1 - q[0, 1])):
            if value < best[1]:
                best = (name, float(value))
        return best

    def segment_obstacle_distance(self, a, b, stop_below: float = -math.inf) -> float:
        """Exact distance from the segment a-b to the nearest obstacle footprint (0 if it
        crosses one; inf without obstacles). Obstacles whose circumscribed circle is farther
        than the best distance so far are skipped; the search stops early once a distance
        below `stop_below` is found."""
        ax, ay, bx, by = float(a[0]), float(a[1]), float(b[0]), float(b[1])
        ex, ey = bx - ax, by - ay
        L2 = ex * ex + ey * ey
        best = math.inf
        for k in range(len(self.centres)):
            cx, cy = self._centres[k]
            c, s = self._cos[k], self._sin[k]
            hx, hy = self._half[k]
            # Cull by the circumscribed circle: centre-to-segment distance minus its radius.
            t = ((cx - ax) * ex + (cy - ay) * ey) / L2 if L2 > 0 else 0.0
            t = 0.0 if t < 0 else (1.0 if t > 1 else t)
            if math.hypot(ax + t * ex - cx, ay + t * ey - cy) - self._circum[k] >= best:
                continue
            au, av = (ax - cx) * c + (ay - cy) * s, -(ax - cx) * s + (ay - cy) * c
            bu, bv = (bx - cx) * c + (by - cy) * s, -(bx - cx) * s + (by - cy) * c
            d = _segment_rectangle_distance(au, av, bu, bv, hx, hy)
            if d < best:
                best = d
                if best < stop_below:
                    return best
        return best

    def _inside_room(self, q, r) -> bool:
        x0, x1, y0, y1 = self.bounds
        return x0 + r <= q[0] <= x1 - r and y0 + r <= q[1] <= y1 - r

    # ------------------------------------------------------------------ fast queries

    def _bounds_at(self, x: float, y: float) -> tuple[float, float]:
        """(lower, upper) bounds of the clearance at (x, y) from the grid."""
        x0, _, y0, _ = self.bounds
        i = min(max(int((x - x0) / self.res), 0), self.nx - 1)
        j = min(max(int((y - y0) / self.res), 0), self.ny - 1)
        cx = x0 + (i + 0.5) * self.res
        cy = y0 + (j + 0.5) * self.res
        off = math.hypot(x - cx, y - cy)
        g = self.grid[i, j]
        return g - off, g + off

    def point_free(self, q, radius: float | None = None) -> bool:
        """The disc of `radius` (default R) at q keeps clear of obstacles and walls."""
        r = self.radius if radius is None else radius
        x, y = float(q[0]), float(q[1])
        if not self._inside_room((x, y), r):
            return False
        lo, hi = self._bounds_at(x, y)
        if lo >= r:
            return True
        if hi < r:
            return False
        self.exact_point_checks += 1
        return float(self.clearance(np.array([x, y]))[0]) >= r

    def segment_free(self, a, b, radius: float | None = None) -> bool:
        """The disc of `radius` (default R) swept from a to b keeps clear (exact)."""
        r = self.radius if radius is None else radius
        ax, ay, bx, by = float(a[0]), float(a[1]), float(b[0]), float(b[1])
        if not (self._inside_room((ax, ay), r) and self._inside_room((bx, by), r)):
            return False   # the room shrunk by r is convex: both ends inside is enough
        length = math.hypot(bx - ax, by - ay)
        s = 0.0
        margin = 1.5 * self.res
        while True:
            t = s / length if length > 0 else 0.0
            lo, hi = self._bounds_at(ax + t * (bx - ax), ay + t * (by - ay))
            if hi < r:
                return False
            if lo < r + margin:   # inconclusive near the boundary: decide exactly
                self.exact_segment_checks += 1
                return self.segment_obstacle_distance((ax, ay), (bx, by), stop_below=r) >= r
            step = lo - r
            if s + step >= length:
                return True
            s += step


def _segment_rectangle_distance(au, av, bu, bv, hx, hy) -> float:
    """Distance from the segment (au, av)-(bu, bv) to the rectangle [-hx, hx] x [-hy, hy]."""
    # Crossing test: clip the segment's parameter range by both slabs (Liang-Barsky).
    t0, t1 = 0.0, 1.0
    for p0, dp, h in ((au, bu - au, hx), (av, bv - av, hy)):
        if dp == 0.0:
            if abs(p0) > h:
                t0, t1 = 1.0, 0.0
                break
            continue
        ta, tb = (-h - p0) / dp, (h - p0) / dp
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            break
    if t0 <= t1:
        return 0.0

    def point_rect(u, v):
        return math.hypot(max(abs(u) - hx, 0.0), max(abs(v) - hy, 0.0))

    best = min(point_rect(au, av), point_rect(bu, bv))
    eu, ev = bu - au, bv - av
    L2 = eu * eu + ev * ev
    for cu, cv in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)):
        t = ((cu - au) * eu + (cv - av) * ev) / L2 if L2 > 0 else 0.0
        t = 0.0 if t < 0 else (1.0 if t > 1 else t)
        best = min(best, math.hypot(au + t * eu - cu, av + t * ev - cv))
    return best
