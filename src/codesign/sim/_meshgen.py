"""Procedural shapes for the EGAD-like object set (private to :mod:`codesign.sim.shapes`).

A family builder has the signature ``build(rng, n_vertices) -> Shape``. It draws all of its
shape parameters from ``rng`` first, then makes

- the display mesh, tessellated to about ``n_vertices`` vertices (watertight, outward), and
- its collision geometry: convex parts given as point sets whose convex hulls cover the
  shape. A convex shape has one part, the same shape rebuilt with about
  :data:`COARSE_VERTICES` vertices. A concave shape is split along its own construction
  (fan sectors of an extruded outline, wedges of a surface of revolution, segments of a
  tube, cones over patches of a star-shaped surface). That follows the shape closely,
  takes milliseconds and, unlike V-HACD, never merges a cavity away.

Shapes come in arbitrary units; :mod:`codesign.sim.shapes` normalises them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh

COARSE_VERTICES = 200
"""Vertex budget of the single collision part of a convex shape."""

_DENSE = 4000  # points of the dense polylines that curves are resampled from
_TURN_TOL = 0.05  # a fan sector may turn right by up to asin(0.05) ~ 3 degrees per corner


@dataclass(frozen=True)
class Shape:
    """A built shape.

    Attributes:
        mesh: display mesh (watertight, faces outward).
        parts: point sets, each (k, 3), whose convex hulls together are the collision shape.
    """

    mesh: trimesh.Trimesh
    parts: tuple[np.ndarray, ...]


Builder = Callable[[np.random.Generator, int], Shape]
Outline = Callable[[int], np.ndarray]  # n -> (about n, 2) counter-clockwise outline


# ------------------------------------------------------------------------ mesh primitives


def pole_grid(rings: np.ndarray, pole_a: np.ndarray, pole_b: np.ndarray) -> trimesh.Trimesh:
    """Close a stack of rings between two poles (the topology of a UV sphere).

    Args:
        rings: (n_rings, n_around, 3) ring vertices, ring 0 next to ``pole_a``.
        pole_a: (3,) first pole.
        pole_b: (3,) last pole.

    Returns:
        Mesh with ``n_rings * n_around + 2`` vertices (fewer where points coincide),
        faces flipped if needed so that its volume is positive.
    """
    n_rings, n_around, _ = rings.shape
    vertices = np.vstack([pole_a[None], rings.reshape(-1, 3), pole_b[None]])
    j = np.arange(n_around)
    jn = (j + 1) % n_around
    faces = [np.column_stack([np.zeros(n_around, int), 1 + j, 1 + jn])]
    for i in range(n_rings - 1):
        a, b = 1 + i * n_around + j, 1 + i * n_around + jn
        c, d = b + n_around, a + n_around
        faces += [np.column_stack([a, d, c]), np.column_stack([a, c, b])]
    last = 1 + (n_rings - 1) * n_around
    tip = len(vertices) - 1
    faces.append(np.column_stack([np.full(n_around, tip), last + jn, last + j]))
    mesh = trimesh.Trimesh(vertices=vertices, faces=np.vstack(faces), process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _grid_counts(n_vertices: int, aspect: float) -> tuple[int, int]:
    """Split a vertex budget into (rings, points per ring) with ``around ~ aspect * rings``."""
    n_rings = max(3, round(np.sqrt(max(n_vertices - 2, 12) / aspect)))
    n_around = max(6, round((n_vertices - 2) / n_rings))
    return n_rings, n_around


def _sphere_grid(n_lat: int, n_lon: int) -> np.ndarray:
    """(n_lat + 2, n_lon, 3) unit directions on a latitude/longitude grid, poles included."""
    theta = np.pi * np.arange(n_lat + 2) / (n_lat + 1)
    phi = 2 * np.pi * np.arange(n_lon) / n_lon
    t, p = np.meshgrid(theta, phi, indexing="ij")
    return np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)


def radial_mesh(radius: Callable[[np.ndarray], np.ndarray], n_vertices: int) -> trimesh.Trimesh:
    """Star-shaped closed surface ``r(u) * u`` over unit directions ``u``.

    Args:
        radius: maps (k, 3) unit directions to (k,) positive radii.
        n_vertices: approximate vertex count.

    Returns:
        Mesh on a latitude/longitude grid.
    """
    n_lat, n_lon = _grid_counts(n_vertices, 2.0)
    dirs = _sphere_grid(n_lat, n_lon)
    points = dirs * radius(dirs.reshape(-1, 3)).reshape(n_lat + 2, n_lon, 1)
    return pole_grid(points[1:-1], points[0, 0], points[-1, 0])


def resample(
    dense: np.ndarray, n: int, corners: tuple[int, ...] = (), closed: bool = False
) -> np.ndarray:
    """Resample a polyline to about ``n`` points evenly by arc length, keeping corners.

    Args:
        dense: (k, d) polyline points.
        n: number of output points.
        corners: indices into ``dense`` that must appear in the output (sharp corners).
            An open polyline always keeps both ends.
        closed: whether the polyline closes on itself (last point joins the first).

    Returns:
        (n', d) points, ``n'`` within a few of ``n``.
    """
    pts = np.vstack([dense, dense[:1]]) if closed else dense
    keep = sorted(set(corners) | ({0} if closed else {0, len(dense) - 1}))
    if closed:
        keep.append(len(dense))
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    out = []
    for start, stop in zip(keep[:-1], keep[1:], strict=True):
        count = max(1, round(n * (arc[stop] - arc[start]) / arc[-1]))
        s = np.linspace(arc[start], arc[stop], count, endpoint=False)
        out.append(np.column_stack([np.interp(s, arc, pts[:, k]) for k in range(pts.shape[1])]))
    if not closed:
        out.append(pts[-1:])
    return np.vstack(out)


def revolve(profile: np.ndarray, n_around: int) -> trimesh.Trimesh:
    """Surface of revolution about the z axis.

    Args:
        profile: (k, 2) points (radius, z), the first and last on the axis (radius 0).
        n_around: number of points around each ring.

    Returns:
        Closed mesh with ``(k - 2) * n_around + 2`` vertices.
    """
    rings = _rings(profile[1:-1], n_around)
    return pole_grid(rings, np.array([0, 0, profile[0, 1]]), np.array([0, 0, profile[-1, 1]]))


def _rings(profile: np.ndarray, n_around: int, angles: np.ndarray | None = None) -> np.ndarray:
    """(k, n_around, 3) points of (radius, z) profile points swept around the z axis."""
    phi = 2 * np.pi * np.arange(n_around) / n_around if angles is None else angles
    r, z = profile[:, :1], profile[:, 1:]
    return np.stack(
        [r * np.cos(phi)[None], r * np.sin(phi)[None], np.repeat(z, len(phi), axis=1)], axis=-1
    )


def _revolve_counts(n_vertices: int) -> tuple[int, int]:
    """(profile points, points around) for a revolve of about ``n_vertices`` vertices."""
    n_rings, _ = _grid_counts(n_vertices, 1.5)
    return n_rings + 1, max(6, round((n_vertices - 2) / max(1, n_rings - 1)))


def extrude(
    outline: np.ndarray,
    height: float,
    n_layers: int,
    n_rings: int,
    twist: float = 0.0,
    taper: float = 1.0,
) -> trimesh.Trimesh:
    """Extrude a star-shaped outline along z; caps are concentric rings around the origin.

    Args:
        outline: (n, 2) counter-clockwise outline, star-shaped with respect to the origin.
        height: extrusion height; the prism spans z in [-height / 2, height / 2].
        n_layers: number of side bands (>= 1).
        n_rings: number of ring bands on each cap (>= 1; the innermost is a fan).
        twist: rotation of the top relative to the bottom, radians.
        taper: scale of the top relative to the bottom.

    Returns:
        Closed mesh with ``n * (n_layers + 1) + 2 * n * (n_rings - 1) + 2`` vertices.
    """
    n = len(outline)
    fractions = 1 - np.arange(1, n_rings) / n_rings
    bottom = [_layer(outline, height, 0.0, twist, taper, f) for f in fractions[::-1]]
    side = [_layer(outline, height, k, twist, taper) for k in np.linspace(0, 1, n_layers + 1)]
    top = [_layer(outline, height, 1.0, twist, taper, f) for f in fractions]
    rings = np.stack(bottom + side + top).reshape(-1, n, 3)
    return pole_grid(rings, np.array([0, 0, -height / 2]), np.array([0, 0, height / 2]))


def _layer(
    outline: np.ndarray,
    height: float,
    k: float,
    twist: float,
    taper: float,
    shrink: float = 1.0,
) -> np.ndarray:
    """(n, 3) outline at fraction ``k`` of the height, twisted, tapered and shrunk."""
    a = twist * k
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    xy = (outline @ rot.T) * (1 + (taper - 1) * k) * shrink
    return np.column_stack([xy, np.full(len(outline), (k - 0.5) * height)])


def extrude_counts(n_vertices: int, n_outline_min: int, cap_share: float) -> tuple[int, int, int]:
    """Split a vertex budget into (outline points, side layers, cap rings) for :func:`extrude`.

    Args:
        n_vertices: approximate total vertex count.
        n_outline_min: fewest outline points (enough to draw the outline's features).
        cap_share: fraction of the vertices spent on the two caps, in (0, 1]; 1 gives a
            single side band (plates).

    Returns:
        (outline points, side layers, cap rings).
    """
    n_outline = max(n_outline_min, round(1.6 * np.sqrt(n_vertices)))
    per_point = max(2.0, n_vertices / n_outline)
    n_rings = max(1, round(cap_share * (per_point - 2) / 2) + 1)
    n_layers = max(1, round(per_point - 2 * (n_rings - 1)) - 1)
    return n_outline, n_layers, n_rings


def tube(path: np.ndarray, normal: np.ndarray, radius: float, n_vertices: int):
    """Capped tube of circular section along a planar curve.

    Args:
        path: (k, 3) dense points of a curve lying in a plane.
        normal: (3,) unit normal of that plane.
        radius: tube radius.
        n_vertices: approximate vertex count.

    Returns:
        Closed mesh; the caps are flat discs at the curve's ends.
    """
    n_rings, n_around = _grid_counts(n_vertices, 0.5)
    pts = resample(path, n_rings)
    return pole_grid(_tube_rings(pts, normal, radius, n_around), pts[0], pts[-1])


def _tube_rings(pts: np.ndarray, normal: np.ndarray, radius: float, n_around: int):
    """(k, n_around, 3) circles of a tube around the points of a planar curve."""
    tangent = np.gradient(pts, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    side = np.cross(normal[None], tangent)
    a = 2 * np.pi * np.arange(n_around) / n_around
    circle = np.cos(a)[None, :, None] * side[:, None] + np.sin(a)[None, :, None] * normal
    return pts[:, None] + radius * circle


# --------------------------------------------------------------------- part primitives


def _turn(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Sine of the turn a -> b -> c (positive: left)."""
    u, v = b - a, c - b
    return float((u[0] * v[1] - u[1] * v[0]) / (np.linalg.norm(u) * np.linalg.norm(v)))


def _convex_with_origin(chain: np.ndarray) -> bool:
    """Whether the polygon (origin, chain...) is convex and counter-clockwise, within tolerance."""
    poly = np.vstack([[0.0, 0.0], chain])
    k = len(poly)
    return all(_turn(poly[i - 1], poly[i], poly[(i + 1) % k]) >= -_TURN_TOL for i in range(k))


def fan_pieces(outline: np.ndarray) -> list[np.ndarray]:
    """Split a star-shaped outline into convex fan sectors around the origin.

    Sectors are grown greedily from a reflex corner so that cuts fall at reflex corners.

    Args:
        outline: (n, 2) counter-clockwise outline, star-shaped with respect to the origin.

    Returns:
        Index arrays into ``outline``; sector ``i`` is the polygon (origin, outline[idx]).
    """
    n = len(outline)
    turns = np.array([_turn(outline[i - 1], outline[i], outline[(i + 1) % n]) for i in range(n)])
    s = int(np.argmin(turns)) if turns.min() < -_TURN_TOL else 0
    pieces, covered = [], 0
    while covered < n:
        chain = [s, (s + 1) % n]
        while covered + len(chain) - 1 < n:
            longer = chain + [(chain[-1] + 1) % n]
            if not _convex_with_origin(outline[longer]):
                break
            chain = longer
        pieces.append(np.array(chain))
        covered += len(chain) - 1
        s = chain[-1]
    return pieces


def prism_parts(
    outline: np.ndarray, height: float, twist: float = 0.0, taper: float = 1.0, n_slabs: int = 1
) -> tuple[np.ndarray, ...]:
    """Convex parts of :func:`extrude` (fan sectors, cut into slabs along z when twisted).

    Args:
        outline: (n, 2) coarse outline, star-shaped with respect to the origin.
        height: extrusion height.
        twist: as in :func:`extrude`.
        taper: as in :func:`extrude`.
        n_slabs: slabs along z (more follow a twist more closely).

    Returns:
        Point sets of the parts.
    """
    levels = np.linspace(0, 1, n_slabs + 1)
    ringed = np.vstack([np.zeros((1, 2)), outline])  # row 0: the origin
    parts = []
    for idx in fan_pieces(outline):
        rows = np.concatenate([[0], idx + 1])
        for lo, hi in zip(levels[:-1], levels[1:], strict=True):
            pts = [_layer(ringed[rows], height, k, twist, taper) for k in (lo, hi)]
            parts.append(np.vstack(pts))
    return tuple(parts)


def radial_parts(
    radius: Callable[[np.ndarray], np.ndarray],
    lat_blocks: int = 4,
    lon_blocks: int = 8,
    step: int = 4,
) -> tuple[np.ndarray, ...]:
    """Convex parts of a star-shaped surface: cones from the origin over grid patches.

    Args:
        radius: as in :func:`radial_mesh`.
        lat_blocks: patches from pole to pole.
        lon_blocks: patches around.
        step: grid intervals along each side of a patch.

    Returns:
        ``lat_blocks * lon_blocks`` point sets of ``(step + 1)**2 + 1`` points each.
    """
    dirs = _sphere_grid(lat_blocks * step - 1, lon_blocks * step)
    pts = dirs * radius(dirs.reshape(-1, 3)).reshape(dirs.shape[:2] + (1,))
    n_lon = pts.shape[1]
    parts = []
    for a in range(lat_blocks):
        for b in range(lon_blocks):
            cols = np.arange(b * step, (b + 1) * step + 1) % n_lon
            patch = pts[a * step : (a + 1) * step + 1][:, cols].reshape(-1, 3)
            parts.append(np.vstack([np.zeros((1, 3)), patch]))
    return tuple(parts)


def revolve_parts(
    pieces: list[tuple[np.ndarray, bool]], n_around: int = 20, n_wedges: int = 16
) -> tuple[np.ndarray, ...]:
    """Convex parts of a surface of revolution from convex pieces of its profile.

    Args:
        pieces: (polygon (k, 2) of (radius, z), full) pairs. A ``full`` piece touches the
            axis and becomes one part swept all the way round; any other piece becomes
            ``n_wedges`` wedges (a wedge's chords deviate from the round surface by
            ``1 - cos(pi / n_wedges)`` of the radius: 2% for 16 wedges).
        n_around: points around a full part.
        n_wedges: wedges of a piece off the axis.

    Returns:
        Point sets of the parts.
    """
    parts = []
    edges = 2 * np.pi * np.arange(n_wedges + 1) / n_wedges
    for polygon, full in pieces:
        if full:
            parts.append(_rings(polygon, n_around).reshape(-1, 3))
        else:
            for lo, hi in zip(edges[:-1], edges[1:], strict=True):
                parts.append(_rings(polygon, 2, np.array([lo, hi])).reshape(-1, 3))
    return tuple(parts)


def slice_parts(profile: np.ndarray, n_slices: int) -> list[tuple[np.ndarray, bool]]:
    """Profile pieces of a solid of revolution ``r = f(z)``: one frustum per z slice.

    Args:
        profile: (k, 2) dense (radius, z) polyline from the axis to the axis, z increasing.
        n_slices: approximate number of slices (slices thinner than 2% of the height are
            merged into the next).

    Returns:
        ``(polygon, True)`` pieces for :func:`revolve_parts`.
    """
    coarse = resample(profile, n_slices + 1)
    min_dz = 0.02 * np.ptp(profile[:, 1])
    bounds = [0]
    for k in range(1, len(coarse)):
        if coarse[k, 1] - coarse[bounds[-1], 1] >= min_dz:
            bounds.append(k)
    bounds[-1] = len(coarse) - 1  # a thin last slice joins the one below it
    pieces = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        chain = coarse[lo : hi + 1]
        axis = np.array([[0.0, chain[0, 1]], [0.0, chain[-1, 1]]])
        pieces.append((np.vstack([axis[:1], chain, axis[1:]]), True))
    return pieces


def tube_parts(
    path: np.ndarray, normal: np.ndarray, radius: float, n_segments: int, closed: bool = False
) -> tuple[np.ndarray, ...]:
    """Convex parts of a tube: hulls of consecutive circles.

    Args:
        path: (k, 3) dense points of a planar curve (open, or closed without repeating its
            first point).
        normal: (3,) unit normal of the curve's plane.
        radius: tube radius.
        n_segments: number of parts.
        closed: whether the curve is a loop.

    Returns:
        ``n_segments`` point sets.
    """
    pts = resample(path, n_segments if closed else n_segments + 1, closed=closed)
    if closed:
        pts = np.vstack([pts[-1:], pts, pts[:1]])  # neighbours for the tangents at the seam
        rings = _tube_rings(pts, normal, radius, 12)[1:-1]
        rings = np.concatenate([rings, rings[:1]])
    else:
        rings = _tube_rings(pts, normal, radius, 12)
    return tuple(np.vstack([rings[i], rings[i + 1]]) for i in range(len(rings) - 1))


def _convex(make: Callable[[int], trimesh.Trimesh], n_vertices: int) -> Shape:
    """A convex shape: display mesh and one coarse part from the same maker."""
    return Shape(make(n_vertices), (np.asarray(make(COARSE_VERTICES).vertices),))


def _unit(rng: np.random.Generator, k: int) -> np.ndarray:
    """(k, 3) directions drawn uniformly on the unit sphere."""
    v = rng.normal(size=(k, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _lines(points: list[tuple[float, float]]) -> tuple[np.ndarray, tuple[int, ...]]:
    """Dense polyline through points, and the indices of those points in it."""
    pts = np.asarray(points, dtype=float)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    counts = np.maximum(2, np.round(_DENSE * seg / seg.sum()).astype(int))
    steps = zip(pts[:-1], pts[1:], counts, strict=True)
    parts = [np.linspace(a, b, c, endpoint=False) for a, b, c in steps]
    corners = tuple(int(i) for i in np.concatenate([[0], np.cumsum(counts)]))
    return np.vstack(parts + [pts[-1:]]), corners


def _revolve_dense(dense: np.ndarray, n_vertices: int, corners: tuple[int, ...] = ()):
    """Revolve a dense (radius, z) polyline resampled to a vertex budget."""
    n_profile, n_around = _revolve_counts(n_vertices)
    return revolve(resample(dense, n_profile, corners=corners), n_around)


def _arc(centre: tuple[float, float], r: float, a0: float, a1: float, k: int) -> np.ndarray:
    a = np.linspace(a0, a1, k)
    return np.column_stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)])


def _polygon(corners: np.ndarray) -> Outline:
    """Outline maker for a polygon (corners kept, sides subdivided)."""
    return lambda n: resample(corners, n, corners=tuple(range(len(corners))), closed=True)


def _polar(radius: Callable[[np.ndarray], np.ndarray]) -> Outline:
    """Outline maker for ``r(theta)`` sampled at evenly spaced angles."""

    def outline(n: int) -> np.ndarray:
        t = 2 * np.pi * np.arange(n) / n
        r = radius(t)
        return np.column_stack([r * np.cos(t), r * np.sin(t)])

    return outline


def _smooth(dense: np.ndarray) -> Outline:
    """Outline maker for a dense closed curve, resampled by arc length."""
    return lambda n: resample(dense, n, closed=True)


def _prism(
    outline: Outline,
    height: float,
    n_vertices: int,
    n_min: int,
    n_coarse: int,
    convex: bool,
    cap_share: float = 0.5,
    twist: float = 0.0,
    taper: float = 1.0,
) -> Shape:
    """An extruded outline with its collision parts.

    Args:
        outline: outline maker, star-shaped with respect to the origin.
        height: extrusion height.
        n_vertices: display vertex budget.
        n_min: fewest display outline points.
        n_coarse: outline points of the collision parts.
        convex: whether the outline is convex (one part) or not (fan sectors).
        cap_share: as in :func:`extrude_counts`.
        twist: as in :func:`extrude`.
        taper: as in :func:`extrude`.

    Returns:
        The shape.
    """
    n_outline, n_layers, n_rings = extrude_counts(n_vertices, n_min, cap_share)
    mesh = extrude(outline(n_outline), height, n_layers, n_rings, twist, taper)
    coarse = outline(n_coarse)
    if convex:
        parts = (np.asarray(extrude(coarse, height, 1, 1, twist, taper).vertices),)
    else:
        twisted = twist != 0.0 or taper != 1.0
        parts = prism_parts(coarse, height, twist, taper, n_slabs=3 if twisted else 1)
    return Shape(mesh, parts)


# ------------------------------------------------------------------ convex solid families


def sphere(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Unit sphere (no parameters; only the tessellation varies)."""
    return _convex(lambda n: radial_mesh(lambda u: np.ones(len(u)), n), n_vertices)


def _ellipsoid_radius(axes: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    return lambda u: 1.0 / np.sqrt(((u / axes) ** 2).sum(axis=1))


def ellipsoid(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Ellipsoid with semi-axes 1 x [0.5, 0.95] x [0.3, 0.9]."""
    axes = np.array([1.0, rng.uniform(0.5, 0.95), rng.uniform(0.3, 0.9)])
    return _convex(lambda n: radial_mesh(_ellipsoid_radius(axes), n), n_vertices)


def box(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Box 1 x [0.4, 0.95] x [0.25, 0.9] with subdivided faces."""
    h, depth = rng.uniform(0.4, 0.95) / 2, rng.uniform(0.25, 0.9)
    corners = np.array([[-0.5, -h], [0.5, -h], [0.5, h], [-0.5, h]])
    return _prism(_polygon(corners), depth, n_vertices, 4, 4, convex=True)


def _superellipsoid_radius(axes: np.ndarray, e1: float, e2: float):
    def radius(u: np.ndarray) -> np.ndarray:
        x, y, z = (np.abs(u) / axes).T
        f = (x ** (2 / e2) + y ** (2 / e2)) ** (e2 / e1) + z ** (2 / e1)
        return f ** (-e1 / 2)

    return radius


def superellipsoid(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Convex superellipsoid (exponents in [0.3, 1.6]: rounded boxes to rounded diamonds)."""
    axes = np.array([1.0, rng.uniform(0.55, 1.0), rng.uniform(0.45, 1.0)])
    e1, e2 = rng.uniform(0.3, 1.6, size=2)
    radius = _superellipsoid_radius(axes, e1, e2)
    return _convex(lambda n: radial_mesh(radius, n), n_vertices)


def _revolve_polygon(points: list[tuple[float, float]], n_vertices: int) -> Shape:
    """A convex solid of revolution from a polygonal (radius, z) profile."""
    dense, corners = _lines(points)
    return _convex(lambda n: _revolve_dense(dense, n, corners), n_vertices)


def cylinder(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Cylinder with height / diameter in [0.4, 2.2]."""
    h = rng.uniform(0.4, 2.2)
    return _revolve_polygon([(0, 0), (0.5, 0), (0.5, h), (0, h)], n_vertices)


def frustum(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Cone frustum: bottom radius 0.5, top radius [0.05, 0.4], height [0.5, 1.5]."""
    top, h = rng.uniform(0.05, 0.4), rng.uniform(0.5, 1.5)
    return _revolve_polygon([(0, 0), (0.5, 0), (top, h), (0, h)], n_vertices)


def capsule(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Capsule with radius 0.5 and straight length [0.2, 1.6]."""
    length = rng.uniform(0.2, 1.6)
    dense = np.vstack(
        [
            _arc((0, -length / 2), 0.5, -np.pi / 2, 0, _DENSE // 3),
            _arc((0, length / 2), 0.5, 0, np.pi / 2, _DENSE // 3),
        ]
    )
    return _convex(lambda n: _revolve_dense(dense, n), n_vertices)


def polyhedron(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Convex hull of 8-14 random points on a random ellipsoid, faces midpoint-subdivided.

    The display mesh is subdivided (flat faces stay flat) as often as ``n_vertices``
    allows, in steps of about 4x.
    """
    k = int(rng.integers(8, 15))
    axes = np.array([1.0, rng.uniform(0.5, 1.0), rng.uniform(0.4, 1.0)])
    hull = trimesh.convex.convex_hull(_unit(rng, k) * axes)
    mesh = hull
    while 4 * len(mesh.vertices) <= n_vertices:
        mesh = mesh.subdivide()
    return Shape(mesh, (np.asarray(hull.vertices),))


# ------------------------------------------------------------------------ concave solids


def mug(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Cylindrical cup with a cavity and a handle attached to the wall."""
    r = 0.5
    h = rng.uniform(0.9, 1.8)
    wall = rng.uniform(0.05, 0.09)
    bottom = rng.uniform(0.05, 0.12)
    reach = rng.uniform(0.2, 0.35)  # how far the handle sticks out
    span = rng.uniform(0.25, 0.4) * h  # half the handle's height
    grip = rng.uniform(0.04, 0.07)  # handle tube radius
    profile = [(0, 0), (r, 0), (r, h), (r - wall, h), (r - wall, bottom), (0, bottom)]
    dense, corners = _lines(profile)
    cup = _revolve_dense(dense, round(0.8 * n_vertices), corners)
    a = np.linspace(-np.pi / 2, np.pi / 2, _DENSE // 4)
    centre_z = bottom + (h - bottom) / 2
    path = np.column_stack(
        [r - wall / 2 + reach * np.cos(a), np.zeros_like(a), centre_z + span * np.sin(a)]
    )
    y = np.array([0.0, 1.0, 0.0])
    handle = tube(path, y, grip, round(0.2 * n_vertices))
    base = np.array([[0, 0], [r, 0], [r, bottom], [0, bottom]])
    side = np.array([[r - wall, bottom], [r, bottom], [r, h], [r - wall, h]])
    parts = revolve_parts([(base, True), (side, False)]) + tube_parts(path, y, grip, 6)
    return Shape(trimesh.util.concatenate([cup, handle]), parts)


def bowl(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Round bowl on a flat foot, open at the top."""
    r, h = 0.5, rng.uniform(0.35, 0.8)
    foot = rng.uniform(0.15, 0.3)
    wall = rng.uniform(0.05, 0.09)
    base = rng.uniform(0.05, 0.1)

    def outer(s: np.ndarray) -> np.ndarray:
        q = s * np.pi / 2
        return np.column_stack([foot + (r - foot) * np.sin(q), h * (1 - np.cos(q))])

    def inner(s: np.ndarray) -> np.ndarray:
        q = s * np.pi / 2
        return np.column_stack([(r - wall) * np.sin(q), base + (h - base) * (1 - np.cos(q))])

    s = np.linspace(0, 1, _DENSE // 2)
    dense = np.vstack([[(0, 0)], outer(s), inner(s[::-1])])
    n_profile, n_around = _revolve_counts(n_vertices)
    mesh = revolve(resample(dense, n_profile, corners=(0, 1, len(s), len(s) + 1)), n_around)
    knots = np.linspace(0, 1, 4)
    pieces = [(np.array([[0, 0], [foot, 0], [0, base]]), True)]
    for lo, hi in zip(knots[:-1], knots[1:], strict=True):
        seg = np.linspace(lo, hi, 4)
        pieces.append((np.vstack([outer(seg), inner(seg[::-1])]), False))
    return Shape(mesh, revolve_parts(pieces, n_wedges=12))


def torus(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Ring torus with tube / ring radius in [0.2, 0.5]."""
    minor = rng.uniform(0.2, 0.5)
    n_minor = max(8, round(np.sqrt(n_vertices * minor)))
    n_major = max(8, round(n_vertices / n_minor))
    mesh = trimesh.creation.torus(1.0, minor, major_sections=n_major, minor_sections=n_minor)
    a = 2 * np.pi * np.arange(_DENSE) / _DENSE
    loop = np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)])
    return Shape(mesh, tube_parts(loop, np.array([0.0, 0, 1]), minor, 16, closed=True))


def _bar(corners: np.ndarray, kernel: np.ndarray, depth: float, n_vertices: int) -> Shape:
    """Extrude a polygon that is star-shaped about ``kernel`` (moved to the origin)."""
    moved = corners - kernel
    return _prism(_polygon(moved), depth, n_vertices, len(corners), len(corners), convex=False)


def l_shape(rng: np.random.Generator, n_vertices: int) -> Shape:
    """L-shaped bar: arms 1 and [0.5, 1] long, [0.2, 0.4] wide, [0.15, 0.4] thick."""
    b, w1, w2 = rng.uniform(0.5, 1.0), rng.uniform(0.2, 0.4), rng.uniform(0.2, 0.4)
    depth = rng.uniform(0.15, 0.4)
    corners = np.array([[0, 0], [1, 0], [1, w1], [w2, w1], [w2, b], [0, b]])
    return _bar(corners, np.array([w2 / 2, w1 / 2]), depth, n_vertices)


def t_shape(rng: np.random.Generator, n_vertices: int) -> Shape:
    """T-shaped bar: top bar 1 long, stem [0.5, 1] long, widths [0.2, 0.4]."""
    b, w1, w2 = rng.uniform(0.5, 1.0), rng.uniform(0.2, 0.4), rng.uniform(0.2, 0.4)
    depth = rng.uniform(0.15, 0.4)
    x, y = w2 / 2, b + w1
    corners = np.array([[-x, 0], [x, 0], [x, b], [0.5, b], [0.5, y], [-0.5, y], [-0.5, b], [-x, b]])
    return _bar(corners, np.array([0.0, b + w1 / 2]), depth, n_vertices)


def _solid_revolve(dense: np.ndarray, n_vertices: int) -> Shape:
    """A concave solid of revolution ``r = f(z)`` cut into frustum slices."""
    return Shape(_revolve_dense(dense, n_vertices), revolve_parts(slice_parts(dense, 14)))


def dumbbell(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Two balls of radii 0.5 and [0.3, 0.5] joined by a neck of radius [0.12, 0.25]."""
    r1, r2 = 0.5, rng.uniform(0.3, 0.5)
    neck = rng.uniform(0.12, 0.25)
    gap = rng.uniform(0.3, 0.9)
    z1, z2 = r1, 2 * r1 + gap + r2
    z = np.linspace(0, z2 + r2, _DENSE)
    ball = np.maximum(
        np.sqrt(np.clip(r1**2 - (z - z1) ** 2, 0, None)),
        np.sqrt(np.clip(r2**2 - (z - z2) ** 2, 0, None)),
    )
    radius = np.where((z > z1) & (z < z2), np.maximum(ball, neck), ball)
    return _solid_revolve(np.column_stack([radius, z]), n_vertices)


def bottle(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Bottle: round-edged body, smooth shoulder, narrow neck with a lip."""
    r = 0.5
    body, shoulder, neck_h = rng.uniform(0.8, 1.6), rng.uniform(0.2, 0.5), rng.uniform(0.3, 0.6)
    neck = rng.uniform(0.15, 0.3)
    fillet = 0.1
    z = np.linspace(0, body + shoulder + neck_h, _DENSE)
    t = np.clip((z - body) / shoulder, 0, 1)
    radius = r + (neck - r) * t * t * (3 - 2 * t)
    rounded = r - fillet + np.sqrt(np.clip(fillet**2 - (fillet - z) ** 2, 0, None))
    radius = np.where(z < fillet, rounded, radius)
    radius = np.where(z > body + shoulder + 0.8 * neck_h, neck * 1.2, radius)
    dense = np.vstack([[(0, 0)], np.column_stack([radius, z]), [(0, z[-1])]])
    return _solid_revolve(dense, n_vertices)


def horseshoe(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Torus arc (C shape) spanning [220, 300] degrees, tube radius [0.12, 0.25]."""
    span = np.radians(rng.uniform(220, 300))
    grip = rng.uniform(0.12, 0.25)
    a = np.linspace(-span / 2, span / 2, _DENSE // 2)
    path = np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)])
    z = np.array([0.0, 0.0, 1.0])
    return Shape(tube(path, z, grip, n_vertices), tube_parts(path, z, grip, 12))


# --------------------------------------------------------------------- irregular solids


def flower(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Flower prism: petal outline ``1 + a cos(k theta)`` (k 4-8), slightly twisted."""
    k = int(rng.integers(4, 9))
    a = rng.uniform(0.2, 0.4)
    sharp = rng.uniform(1.0, 3.0)
    depth, twist = rng.uniform(0.25, 0.6), rng.uniform(0.0, np.pi / k)

    def radius(t: np.ndarray) -> np.ndarray:
        c = np.cos(k * t)
        return 1 + a * np.sign(c) * np.abs(c) ** (1 / sharp)

    return _prism(_polar(radius), depth, n_vertices, 16 * k, 8 * k, False, 0.45, twist)


def star_prism(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Sharp star (5-8 points), twisted and tapered along its axis."""
    k = int(rng.integers(5, 9))
    inner = rng.uniform(0.35, 0.6)
    depth = rng.uniform(0.3, 0.9)
    twist, taper = rng.uniform(0.0, np.pi / k), rng.uniform(0.55, 1.0)
    t = np.pi * np.arange(2 * k) / k
    r = np.where(np.arange(2 * k) % 2 == 0, 1.0, inner)
    corners = np.column_stack([r * np.cos(t), r * np.sin(t)])
    return _prism(_polygon(corners), depth, n_vertices, 2 * k, 2 * k, False, 0.4, twist, taper)


def gear(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Spur-gear-like prism: 8-16 trapezoidal teeth."""
    k = int(rng.integers(8, 17))
    root = rng.uniform(0.72, 0.87)
    depth = rng.uniform(0.2, 0.5)
    pitch = 2 * np.pi / k
    steps = ((0.0, root), (0.3, 1.0), (0.5, 1.0), (0.8, root))
    angles = [(i + f) * pitch for i in range(k) for f, _ in steps]
    radii = [rr for _ in range(k) for _, rr in steps]
    corners = np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
    return _prism(_polygon(corners), depth, n_vertices, 4 * k, 4 * k, False, 0.45)


def bumpy_sphere(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Ellipsoid displaced by smooth random noise (24 random Fourier features)."""
    axes = np.array([1.0, rng.uniform(0.7, 1.0), rng.uniform(0.6, 1.0)])
    amplitude = rng.uniform(0.12, 0.22)
    dirs = _unit(rng, 24) * rng.uniform(3.0, 8.0, size=(24, 1))
    phase = rng.uniform(0, 2 * np.pi, size=24)
    base = _ellipsoid_radius(axes)

    def radius(u: np.ndarray) -> np.ndarray:
        noise = np.sin(u @ dirs.T + phase).sum(axis=1) / np.sqrt(24)
        return base(u) * (1 + amplitude * np.clip(noise, -2.5, 2.5))

    return Shape(radial_mesh(radius, n_vertices), radial_parts(radius))


def knobby(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Sphere with 6-14 round knobs (Gaussian bumps in random directions)."""
    m = int(rng.integers(6, 15))
    centres = _unit(rng, m)
    height = rng.uniform(0.25, 0.6, size=m)
    width = rng.uniform(0.15, 0.3, size=m)

    def radius(u: np.ndarray) -> np.ndarray:
        return 1 + (height * np.exp((u @ centres.T - 1) / width**2)).sum(axis=1)

    return Shape(radial_mesh(radius, n_vertices), radial_parts(radius))


def pinched(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Concave superellipsoid (exponents in [2.3, 3.5]): a star with pinched faces."""
    axes = np.array([1.0, rng.uniform(0.6, 1.0), rng.uniform(0.6, 1.0)])
    e1, e2 = rng.uniform(2.3, 3.5, size=2)
    radius = _superellipsoid_radius(axes, e1, e2)
    return Shape(radial_mesh(radius, n_vertices), radial_parts(radius, 6, 12, 3))


# ------------------------------------------------------------------------------- plates


def _plate(
    outline: Outline,
    rng: np.random.Generator,
    n_vertices: int,
    n_min: int,
    n_coarse: int,
    convex: bool,
) -> Shape:
    """A plate: one side band, thickness [0.05, 0.15] of the outline's largest width."""
    ratio = rng.uniform(0.05, 0.15)
    width = float(np.ptp(outline(n_coarse), axis=0).max())
    return _prism(outline, ratio * width, n_vertices, n_min, n_coarse, convex, cap_share=1.0)


def plate_rect(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Rectangular plate 1 x [0.35, 1]."""
    h = rng.uniform(0.35, 1.0) / 2
    corners = np.array([[-0.5, -h], [0.5, -h], [0.5, h], [-0.5, h]])
    return _plate(_polygon(corners), rng, n_vertices, 4, 4, True)


def plate_disc(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Round plate."""
    return _plate(_polar(lambda t: np.full_like(t, 0.5)), rng, n_vertices, 24, 48, True)


def plate_ellipse(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Elliptic plate with axis ratio [0.45, 0.85]."""
    b = rng.uniform(0.45, 0.85)

    def radius(t: np.ndarray) -> np.ndarray:
        return 0.5 * b / np.sqrt((b * np.cos(t)) ** 2 + np.sin(t) ** 2)

    return _plate(_polar(radius), rng, n_vertices, 24, 48, True)


def plate_polygon(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Regular polygon plate: triangle, pentagon, hexagon or octagon."""
    k = int(rng.choice([3, 5, 6, 8]))
    t = 2 * np.pi * np.arange(k) / k + rng.uniform(0, 2 * np.pi / k)
    corners = 0.5 * np.column_stack([np.cos(t), np.sin(t)])
    return _plate(_polygon(corners), rng, n_vertices, k, k, True)


def plate_rounded(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Rounded rectangle 1 x [0.4, 0.9], corner radius [0.1, 0.45] of the short side."""
    h = rng.uniform(0.4, 0.9) / 2
    c = rng.uniform(0.1, 0.45) * 2 * h
    q = _DENSE // 4
    dense = np.vstack(
        [
            _arc((0.5 - c, -h + c), c, -np.pi / 2, 0, q),
            _arc((0.5 - c, h - c), c, 0, np.pi / 2, q),
            _arc((-0.5 + c, h - c), c, np.pi / 2, np.pi, q),
            _arc((-0.5 + c, -h + c), c, np.pi, 3 * np.pi / 2, q),
        ]
    )
    return _plate(_smooth(dense), rng, n_vertices, 24, 48, True)


def plate_stadium(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Stadium (slot) plate: 1 long, [0.3, 0.6] wide."""
    r = rng.uniform(0.3, 0.6) / 2
    q = _DENSE // 2
    dense = np.vstack(
        [
            _arc((0.5 - r, 0), r, -np.pi / 2, np.pi / 2, q),
            _arc((r - 0.5, 0), r, np.pi / 2, 1.5 * np.pi, q),
        ]
    )
    return _plate(_smooth(dense), rng, n_vertices, 24, 48, True)


def plate_notched(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Rectangle 1 x [0.5, 1] with V notches at the middle of 1-4 of its sides."""
    h = rng.uniform(0.5, 1.0) / 2
    notched = rng.permutation(4)[: int(rng.integers(1, 5))]
    depth = rng.uniform(0.2, 0.45)  # fraction of the half-size the notch cuts in
    mouth = rng.uniform(0.1, 0.25)  # notch half-width, fraction of the side length
    half = (0.5, h, 0.5, h)  # distance of each side from the centre: +x, +y, -x, -y
    along = (h, 0.5, h, 0.5)  # half-length of each side
    corners = []
    for side in range(4):
        normal = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)][side], dtype=float)
        tangent = np.array([-normal[1], normal[0]])
        corners.append(half[side] * normal - along[side] * tangent)
        if side in notched:
            m = mouth * 2 * along[side]
            corners.append(half[side] * normal - m * tangent)
            corners.append((1 - depth) * half[side] * normal)
            corners.append(half[side] * normal + m * tangent)
    corners = np.array(corners)
    return _plate(_polygon(corners), rng, n_vertices, len(corners), len(corners), False)


def plate_scalloped(rng: np.random.Generator, n_vertices: int) -> Shape:
    """Disc with a wavy (scalloped) rim: 5-12 lobes of depth [0.08, 0.2]."""
    k = int(rng.integers(5, 13))
    a = rng.uniform(0.08, 0.2)
    outline = _polar(lambda t: 0.5 * (1 - a * (1 - np.cos(k * t)) / 2))
    return _plate(outline, rng, n_vertices, 12 * k, 8 * k, False)


@dataclass(frozen=True)
class Family:
    """A shape family.

    Attributes:
        build: ``build(rng, n_vertices) -> Shape``.
        convex: whether every member is convex (then it has a single collision part).
        plate: whether members are thin plates (for lateral grasps), thickness along z.
    """

    build: Builder
    convex: bool
    plate: bool = False


FAMILIES: dict[str, Family] = {
    "sphere": Family(sphere, True),
    "ellipsoid": Family(ellipsoid, True),
    "box": Family(box, True),
    "cylinder": Family(cylinder, True),
    "capsule": Family(capsule, True),
    "frustum": Family(frustum, True),
    "polyhedron": Family(polyhedron, True),
    "superellipsoid": Family(superellipsoid, True),
    "mug": Family(mug, False),
    "bowl": Family(bowl, False),
    "torus": Family(torus, False),
    "l_shape": Family(l_shape, False),
    "t_shape": Family(t_shape, False),
    "dumbbell": Family(dumbbell, False),
    "bottle": Family(bottle, False),
    "horseshoe": Family(horseshoe, False),
    "flower": Family(flower, False),
    "star_prism": Family(star_prism, False),
    "gear": Family(gear, False),
    "bumpy_sphere": Family(bumpy_sphere, False),
    "knobby": Family(knobby, False),
    "pinched": Family(pinched, False),
    "plate_rect": Family(plate_rect, True, plate=True),
    "plate_disc": Family(plate_disc, True, plate=True),
    "plate_ellipse": Family(plate_ellipse, True, plate=True),
    "plate_polygon": Family(plate_polygon, True, plate=True),
    "plate_rounded": Family(plate_rounded, True, plate=True),
    "plate_stadium": Family(plate_stadium, True, plate=True),
    "plate_notched": Family(plate_notched, False, plate=True),
    "plate_scalloped": Family(plate_scalloped, False, plate=True),
}
