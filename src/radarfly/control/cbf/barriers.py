"""Barrier functions of the CBF safety filter and the fast evaluators behind them.

Every barrier is a function ``h(p)`` of the position alone (m), safe where ``h >= 0``. After feedback
linearisation the translational dynamics are ``p'' = v + d`` (v the desired acceleration), so each barrier has
relative degree 2 and the filter needs, at the current position p and velocity p' (m/s):

* ``h``  the barrier value, m;
* ``G``  its gradient, dimensionless (m/m), so that ``h' = G . p'``;
* ``hd`` its time derivative ``h' = G . p'``, m/s;
* ``c``  the curvature term ``p'^T Hess(h) p'``, m/s^2, so that ``h'' = G . (v + d) + c``.

Evaluators here return these four quantities, vectorised over barriers where there are many (radars) and in
plain Python floats where there is one (terrain): a filter step has a budget of tens of microseconds, and
numpy's per-call overhead (about 0.5 us) dominates arrays of a few elements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from radarfly.world.radar import Radar
from radarfly.world.terrain import Terrain

#: Cells per side of the blocks whose maxima bound a surface cheaply (:meth:`GridSurface.upper_bound`).
BLOCK = 16

#: Largest number of nodes of the terrain model's sampling grid (3 floats each: 96 MB at the cap).
MAX_TERRAIN_NODES = 4_000_000

_LN2 = math.log(2.0)

#: Finite value standing in for "no shadow here" (a masking-ray height far below any terrain), m.
NO_SHADOW_Z = -1.0e6

# ---- surfaces on node grids --------------------------------------------------------------------------


class GridSurface:
    """A surface ``z = f(x, y)`` on a node grid, evaluated at one point in a few microseconds.

    Values are bilinear between nodes; the gradient is the bilinear interpolation of node gradients, so it
    is continuous, and the curvature term comes from the derivative of that gradient field (bounded,
    piecewise constant per cell). Plain Python floats on purpose: one point per call, where numpy's
    per-call overhead would dominate.

    Parameters
    ----------
    nodes
        (ny, nx, 3) array of (value m, df/dx, df/dy) at node (i, j) = (origin_x + j cell, origin_y + i cell).
    cell
        Node spacing, m.
    origin
        Position of node (0, 0), m.
    error
        Bound on |bilinear value - true surface|, m (measured at the cell centres, or 0 where exact).
    outside
        Value returned (with zero slopes) outside the grid; None: clamp to the nearest edge.
    hole
        ``(x, y, radius)``, m: a disc where the surface also reports ``outside`` (and whose cells do not
        count in ``error``); None: no hole.
    """

    def __init__(
        self,
        nodes: np.ndarray,
        cell: float,
        origin: tuple[float, float],
        error: float,
        outside: float | None = None,
        hole: tuple[float, float, float] | None = None,
    ) -> None:
        self.cell = float(cell)
        self.origin = (float(origin[0]), float(origin[1]))
        self.error = float(error)
        self.outside = outside
        self.hole = hole
        self._nodes = np.ascontiguousarray(nodes, dtype=float).ravel()
        self.shape = (int(nodes.shape[0]), int(nodes.shape[1]))
        self._block_max = _block_maxima(np.asarray(nodes[..., 0], dtype=float), BLOCK)

    @classmethod
    def sample(
        cls,
        f: Any,
        df: Any | None,
        lo: tuple[float, float],
        hi: tuple[float, float],
        cell: float,
        outside: float | None = None,
        hole: tuple[float, float, float] | None = None,
    ) -> GridSurface:
        """Sample ``f(X, Y)`` (vectorised, m) on nodes every ``cell`` m covering [lo, hi]; measure the error.

        ``df(X, Y) -> (df/dx, df/dy)`` gives exact node gradients; None: central differences of the nodes.
        ``outside`` and ``hole`` are as in the constructor.
        """
        n = np.ceil((np.asarray(hi) - np.asarray(lo)) / cell).astype(int) + 1
        xs, ys = lo[0] + cell * np.arange(max(n[0], 2)), lo[1] + cell * np.arange(max(n[1], 2))
        gxs, gys = np.meshgrid(xs, ys)
        z = np.asarray(f(gxs, gys), dtype=float)
        if df is not None:
            dzx, dzy = df(gxs, gys)
        else:
            dzy, dzx = np.gradient(z, cell)
        # Bilinear error of a smooth surface peaks near the cell centres: measure it there.
        cx, cy = np.meshgrid(xs[:-1] + 0.5 * cell, ys[:-1] + 0.5 * cell)
        centre = 0.25 * (z[:-1, :-1] + z[:-1, 1:] + z[1:, :-1] + z[1:, 1:])
        miss = np.abs(np.asarray(f(cx, cy)) - centre)
        if hole is not None:
            miss = np.where(np.hypot(cx - hole[0], cy - hole[1]) < hole[2] + cell, 0.0, miss)
        nodes = np.stack([z, dzx, dzy], axis=-1)
        return cls(nodes, cell, (float(lo[0]), float(lo[1])), float(np.max(miss)), outside, hole)

    @property
    def values(self) -> np.ndarray:
        """Node values (ny, nx), m."""
        return self._nodes.reshape(*self.shape, 3)[..., 0]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the nodes, m."""
        ny, nx = self.shape
        ox, oy = self.origin
        return ox, ox + (nx - 1) * self.cell, oy, oy + (ny - 1) * self.cell

    def upper_bound(self, x: float, y: float) -> float:
        """Return an upper bound of the value near (x, y), m: the largest node of its block of cells.

        Cheap (one lookup); :meth:`evaluate` never returns more at (x, y).
        """
        ny, nx = self.shape
        u = min(max((x - self.origin[0]) / self.cell, 0.0), nx - 1.0)
        w = min(max((y - self.origin[1]) / self.cell, 0.0), ny - 1.0)
        j, i = min(int(u), nx - 2) // BLOCK, min(int(w), ny - 2) // BLOCK
        bound = float(self._block_max[i, j])
        return bound if self.outside is None else max(bound, self.outside)

    def evaluate(self, x: float, y: float, vx: float, vy: float) -> tuple[float, float, float, float]:
        """Value (m), slopes df/dx, df/dy (m/m) and ``v_xy^T Hess(f) v_xy`` (m/s^2) at (x, y).

        ``(vx, vy)`` is the horizontal velocity, m/s.
        """
        ny, nx = self.shape
        u = (x - self.origin[0]) / self.cell
        w = (y - self.origin[1]) / self.cell
        if self.outside is not None:
            if not (0.0 <= u <= nx - 1.0 and 0.0 <= w <= ny - 1.0):
                return self.outside, 0.0, 0.0, 0.0
            if self.hole is not None:
                hx, hy, hr = self.hole
                if (x - hx) * (x - hx) + (y - hy) * (y - hy) < hr * hr:
                    return self.outside, 0.0, 0.0, 0.0
        u = min(max(u, 0.0), nx - 1.0)
        w = min(max(w, 0.0), ny - 1.0)
        j, i = min(int(u), nx - 2), min(int(w), ny - 2)
        fu, fv = u - j, w - i
        k = 3 * (i * nx + j)
        h00, gx00, gy00, h01, gx01, gy01 = self._nodes[k : k + 6].tolist()
        k += 3 * nx
        h10, gx10, gy10, h11, gx11, gy11 = self._nodes[k : k + 6].tolist()
        value = h00 + fu * (h01 - h00) + fv * (h10 - h00 + fu * (h00 - h01 - h10 + h11))
        cx, cy = gx00 - gx01 - gx10 + gx11, gy00 - gy01 - gy10 + gy11
        gx = gx00 + fu * (gx01 - gx00) + fv * (gx10 - gx00 + fu * cx)
        gy = gy00 + fu * (gy01 - gy00) + fv * (gy10 - gy00 + fu * cy)
        inv = 1.0 / self.cell
        jxx, jxy = (gx01 - gx00 + fv * cx) * inv, (gx10 - gx00 + fu * cx) * inv
        jyx, jyy = (gy01 - gy00 + fv * cy) * inv, (gy10 - gy00 + fu * cy) * inv
        curvature = vx * (jxx * vx + jxy * vy) + vy * (jyx * vx + jyy * vy)
        return value, gx, gy, curvature


def _block_maxima(values: np.ndarray, block: int) -> np.ndarray:
    """Max of ``values`` over blocks of ``block`` cells, each with its far edge row/column of nodes."""
    ny, nx = values.shape
    rows = [values[i : i + block + 1].max(axis=0) for i in range(0, max(ny - 1, 1), block)]
    by_row = np.array(rows)
    cols = [by_row[:, j : j + block + 1].max(axis=1) for j in range(0, max(nx - 1, 1), block)]
    return np.array(cols).T


class FlatSurface:
    """Level ground: the trivial :class:`GridSurface`."""

    def __init__(self, elevation: float) -> None:
        self.elevation = float(elevation)
        self.error = 0.0

    def evaluate(self, x: float, y: float, vx: float, vy: float) -> tuple[float, float, float, float]:
        """Elevation (m), zero slopes and zero curvature."""
        return self.elevation, 0.0, 0.0, 0.0


def terrain_surface(
    terrain: Terrain, bounds: np.ndarray, *, max_nodes: int = MAX_TERRAIN_NODES
) -> GridSurface | FlatSurface:
    """Build the terrain's fast surface over the flight volume ``bounds`` ((3, 2), m).

    Flat terrain is a constant; grid and DEM terrain use their own nodes (exact heights, central-difference
    node gradients); analytic terrain (hills) is sampled every min(2 m, feature/8) with its exact gradients
    over the bounds plus two cells, coarsened to at most ``max_nodes`` nodes. The surface's ``error`` is
    what the filter adds to the clearance.
    """
    if terrain.kind == "flat":
        return FlatSurface(float(terrain.height(0.0, 0.0)))
    grid = terrain.grid
    if grid is not None:
        elevation, cell, origin = grid
        gy, gx = np.gradient(np.asarray(elevation, dtype=float), cell)
        return GridSurface(np.stack([elevation, gx, gy], axis=-1), cell, origin, 0.0)
    b = np.asarray(bounds, dtype=float)
    cell = _cell_for(min(2.0, terrain.feature_size / 8.0), b[0], b[1], max_nodes)
    lo = (float(b[0, 0] - 2 * cell), float(b[1, 0] - 2 * cell))
    hi = (float(b[0, 1] + 2 * cell), float(b[1, 1] + 2 * cell))
    return GridSurface.sample(terrain.height, terrain.gradient, lo, hi, cell)


def _cell_for(cell: float, xr: np.ndarray, yr: np.ndarray, max_nodes: int) -> float:
    """``cell`` (m), coarsened so a grid over the x and y ranges has at most ``max_nodes`` nodes."""
    nodes = (float(xr[1] - xr[0]) / cell + 5.0) * (float(yr[1] - yr[0]) / cell + 5.0)
    return cell * math.sqrt(nodes / max_nodes) if nodes > max_nodes else cell


# ---- terrain shadows ----------------------------------------------------------------------------------


def shadow_surface(
    radar: Radar,
    terrain: Terrain,
    bounds: np.ndarray,
    reach: float,
    *,
    cell: float = 2.0,
    floor: float = 0.0,
    max_nodes: int = MAX_TERRAIN_NODES // 4,
) -> GridSurface | None:
    """Radar's masking-ray height ``z_mask(x, y)`` (m) on a grid within ``reach`` (horizontal, m), or None.

    Sampled from the radar's own horizon table (:meth:`HorizonTable.mask_height`, so it agrees with
    ``World.detected``) every ``cell`` m over the square of half-side ``reach`` around the antenna (cut at
    the table's range), clipped to ``bounds``. Outside it, and within 5 cells of the antenna (where the
    masking ray's height is singular and the vehicle is deep inside the coverage sphere anyway), the surface
    reports :data:`NO_SHADOW_Z` (no shadow: the safe side).

    None when the radar has no shadow worth a barrier: no node of its horizon table within ``reach`` has the
    mask more than ``floor`` m above the terrain (always so on flat ground). The sphere alone is stricter,
    so a shadow thinner than the nodes' spacing, missed here, errs on the safe side.
    """
    table = radar.horizon
    if table is None:
        raise ValueError(f"radar {radar.name!r} is not bound to a terrain: no horizon table")
    reach = min(float(reach), table.max_range)
    hole = 5.0 * cell
    if terrain.kind == "flat" or not _table_has_shadow(radar, terrain, reach, hole, floor):
        return None
    b = np.asarray(bounds, dtype=float)
    lo = (max(radar.x - reach, float(b[0, 0]) - 2 * cell), max(radar.y - reach, float(b[1, 0]) - 2 * cell))
    hi = (min(radar.x + reach, float(b[0, 1]) + 2 * cell), min(radar.y + reach, float(b[1, 1]) + 2 * cell))
    if lo[0] >= hi[0] or lo[1] >= hi[1]:
        return None
    cell = _cell_for(cell, np.array([lo[0], hi[0]]), np.array([lo[1], hi[1]]), max_nodes)
    foot = (radar.x, radar.y, max(hole, 5.0 * cell))
    return GridSurface.sample(table.mask_height, None, lo, hi, cell, outside=NO_SHADOW_Z, hole=foot)


def _table_has_shadow(radar: Radar, terrain: Terrain, reach: float, hole: float, floor: float) -> bool:
    """Tell whether the mask is ``floor`` m above the terrain at a table node ``hole`` to ``reach`` m out."""
    table = radar.horizon
    assert table is not None
    keep = (table.ranges >= hole) & (table.ranges <= reach)
    rng = table.ranges[keep]
    if rng.size == 0:
        return False
    slope = table.slope[:, keep]
    cos, sin = np.cos(table.azimuths)[:, None], np.sin(table.azimuths)[:, None]
    for start in range(0, len(cos), 256):  # bounded memory for big tables
        part = slice(start, start + 256)
        ground = terrain.height(radar.x + cos[part] * rng, radar.y + sin[part] * rng)
        # the mask's height in the local frame: with the Earth's curvature it bends by lowering * r^2
        if np.any(table.antenna[2] + rng * slope[part] + table.lowering * rng * rng - ground > floor):
            return True
    return False


def smooth_max(
    a: tuple[float, float, float, float, float, float],
    b: tuple[float, float, float, float, float, float],
    sharpness: float,
) -> tuple[float, float, float, float, float, float]:
    """Conservative smooth maximum of two barriers, each (h, Gx, Gy, Gz, hd, c), by log-sum-exp.

    ``h = (1/k) ln(e^{k h_a} + e^{k h_b}) - ln(2)/k`` lies in ``[max(h_a, h_b) - ln(2)/k, max(h_a, h_b)]``:
    never above the true maximum (so ``h >= 0`` implies ``h_a >= 0`` or ``h_b >= 0``), at most ln(2)/k below
    it, the gap largest where h_a = h_b. Its gradient is the softmax blend ``w_a G_a + w_b G_b`` and its
    curvature term is ``w_a c_a + w_b c_b + k w_a w_b (hd_a - hd_b)^2`` (the last part is >= 0).

    Parameters
    ----------
    a, b
        The two barriers: h (m), gradient (m/m), hd = G . p' (m/s), c = p'^T Hess(h) p' (m/s^2).
    sharpness
        k, 1/m.
    """
    gap = a[0] - b[0]
    kg = sharpness * abs(gap)
    top = a[0] if gap >= 0.0 else b[0]
    h = top + (math.log1p(math.exp(-kg)) - _LN2) / sharpness
    wa = 0.5 * (1.0 + math.tanh(0.5 * sharpness * gap))  # the logistic sigmoid, overflow-free
    wb = 1.0 - wa
    dhd = a[4] - b[4]
    return (
        h,
        wa * a[1] + wb * b[1],
        wa * a[2] + wb * b[2],
        wa * a[3] + wb * b[3],
        wa * a[4] + wb * b[4],
        wa * a[5] + wb * b[5] + sharpness * wa * wb * dhd * dhd,
    )


# ---- barrier terms ------------------------------------------------------------------------------------

#: One barrier at the current state: ``(h m, Gx, Gy, Gz m/m, hd = G . p' m/s, c = p'^T Hess(h) p' m/s^2)``.
Term = tuple[float, float, float, float, float, float]


def sphere_term(
    antenna: tuple[float, float, float],
    rho: float,
    x: float,
    y: float,
    z: float,
    vx: float,
    vy: float,
    vz: float,
) -> Term:
    """Coverage-sphere barrier ``h = |p - a| - rho`` (rho = coverage radius + margin, m) at p, p' (m, m/s).

    Its Hessian is ``(I - n n^T) / |p - a|``, so ``c = |p'_perp|^2 / |p - a| >= 0``: moving round the sphere
    only ever relaxes its row.
    """
    dx, dy, dz = x - antenna[0], y - antenna[1], z - antenna[2]
    r = max(math.sqrt(dx * dx + dy * dy + dz * dz), 1e-9)
    inv = 1.0 / r
    gx, gy, gz = dx * inv, dy * inv, dz * inv
    hd = gx * vx + gy * vy + gz * vz
    return r - rho, gx, gy, gz, hd, (vx * vx + vy * vy + vz * vz - hd * hd) * inv


def shadow_term(
    surface: GridSurface, depth: float, x: float, y: float, z: float, vx: float, vy: float, vz: float
) -> Term:
    """Shadow barrier ``h = z_mask(x, y) - z - depth - surface.error`` (m): ``depth`` m below the mask."""
    zm, mgx, mgy, mc = surface.evaluate(x, y, vx, vy)
    return zm - z - depth - surface.error, mgx, mgy, -1.0, mgx * vx + mgy * vy - vz, mc


# every barrier term takes the state (x, y, z, vx, vy, vz) as floats: alike signatures, different barriers
def terrain_term(
    surface: GridSurface | FlatSurface,
    clearance: float,
    x: float,
    y: float,
    z: float,
    vx: float,
    vy: float,
    vz: float,
) -> Term:
    """Terrain barrier ``h = z - terrain(x, y) - clearance - surface.error`` (m)."""
    height, gx, gy, curvature = surface.evaluate(x, y, vx, vy)
    # G = (-dh/dx, -dh/dy, 1), and p'^T Hess(h) p' is minus the terrain's own curvature term.
    return z - height - clearance - surface.error, -gx, -gy, 1.0, vz - gx * vx - gy * vy, -curvature


# ---- acceleration limits ------------------------------------------------------------------------------


@dataclass(frozen=True)
class AccelerationLimits:
    """The tilt and thrust limits on the desired acceleration v, as a polytope (an inner approximation).

    The exact set is ``|v_xy| <= (v3 + g) tan(tilt_max)`` (a cone) with ``m |v + g e3| <= U1_max``; the
    polytope keeps ``v3 + g`` in ``[accel_min, accel_max cos(tilt_max)]`` (so the thrust stays below U1_max at
    any allowed tilt) and replaces the cone by ``n_facets`` planes tangent to the cone shrunk by
    ``cos(pi / n_facets)`` (the polygon inscribed in each circle).

    Attributes
    ----------
    rows
        (n_facets, 3) facet normals: ``rows @ v <= rhs``.
    rhs
        (n_facets,) right-hand sides, m/s^2.
    v3_min, v3_max
        Bounds on v3, m/s^2.
    tan_eff
        Effective tangent of the facets' cone, tan(tilt_max) cos(pi / n_facets).
    g
        Gravity, m/s^2.
    """

    rows: np.ndarray
    rhs: np.ndarray
    v3_min: float
    v3_max: float
    tan_eff: float
    g: float

    @classmethod
    def build(
        cls, *, tilt_max_deg: float, accel_min: float, accel_max: float, g: float, n_facets: int
    ) -> AccelerationLimits:
        """Facets from the tilt limit (deg) and the range of ``v3 + g`` (m/s^2) the thrust allows."""
        tilt = math.radians(tilt_max_deg)
        tan_eff = math.tan(tilt) * math.cos(math.pi / n_facets)
        angles = 2.0 * np.pi * np.arange(n_facets) / n_facets
        rows = np.column_stack([np.cos(angles), np.sin(angles), np.full(n_facets, -tan_eff)])
        return cls(
            rows=rows,
            rhs=np.full(n_facets, tan_eff * g),
            v3_min=accel_min - g,
            v3_max=accel_max * math.cos(tilt) - g,
            tan_eff=tan_eff,
            g=g,
        )

    @property
    def max_norm(self) -> float:
        """Largest |v| over the polytope, m/s^2 (at a vertex of the top or bottom polygon)."""
        stretch = 1.0 / math.cos(math.pi / len(self.rhs))
        ends = (self.v3_min, self.v3_max)
        return max(math.hypot(v3, self.tan_eff * (v3 + self.g) * stretch) for v3 in ends)

    def contains(self, v: np.ndarray, tol: float = 1e-9) -> bool:
        """Whether ``v`` (3,) m/s^2 satisfies every limit."""
        return bool(
            self.v3_min - tol <= v[2] <= self.v3_max + tol and np.all(self.rows @ v <= self.rhs + tol)
        )

    def clip(self, v: np.ndarray) -> np.ndarray:
        """Return a point of the polytope near ``v``: v3 clamped, v_xy scaled into the inscribed circle."""
        v3 = min(max(float(v[2]), self.v3_min), self.v3_max)
        radius = self.tan_eff * (v3 + self.g)
        vxy = math.hypot(float(v[0]), float(v[1]))
        scale = 1.0 if vxy <= radius else radius / vxy
        return np.array([v[0] * scale, v[1] * scale, v3])
