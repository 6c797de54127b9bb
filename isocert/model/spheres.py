"""Spheres that contain every moving link of a robot: the ``robot.control_points: auto`` model.

Pure geometry from the URDF XML: no PyBullet, no file IO beyond reading the URDF and the mesh
files it names (meshes are read with ``trimesh``). Units: m; points in the link frame.

Per shape (one ``<collision>`` element; ``<visual>`` when a link has no collision element):

1. a convex polytope P that contains the shape: the 8 corners of a box; a prism with
   ``PRISM_SIDES`` sides circumscribed about a cylinder (its edges touch the cylinder, so P
   reaches at most r (1/cos(pi/k) - 1) = 0.48 % of r further); the hull of two circumscribed
   polyhedral spheres for a capsule; the convex hull of a mesh's vertices (PyBullet collides
   a moving mesh as its convex hull too). A ``<sphere>`` is its own sphere.
2. the chain axis: the shape's own axis (cylinder, capsule), its longest edge (box), or the
   principal axis of the hull vertices (mesh).
3. greedy slabs along the axis: each slab is extended as far as its sphere keeps the radial
   overshoot R - rho <= ``overshoot_m`` (rho: the radius of the smallest cylinder about the
   chain axis through the sphere's centre that holds the slab's piece of P), then the next
   slab starts. The piece P n slab is the hull of P's vertices in the slab and of P's edges'
   crossings of the slab's two planes, so a sphere holding those points holds the piece
   (spheres are convex): the union contains P, which contains the shape. Greedy is not
   proven minimal for every shape: on a cylinder it gives the closed-form minimum for
   spheres centred on the axis, and the count is non-increasing in the overshoot on the
   UR5 and the Panda (tests).

The radial overshoot is what the key bounds. At the two ends of a chain a sphere also reaches
beyond the shape's end face along the axis (a sphere that holds a disk of radius rho is at
least rho wide): ``LinkSpheres.end_bulge_m`` reports it. Links are assumed tube-like, as robot
links are; a flat plate would be covered by a row of spheres as wide as the plate.

Verified at build time: ``SAMPLES_PER_SHAPE`` points drawn (seeded) on each shape's true
surface, and every mesh vertex, must lie inside some sphere; otherwise ``ModelError``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError

FloatArray = NDArray[np.float64]
Source = Literal["collision", "visual"]

__all__ = [
    "DEFAULT_OVERSHOOT_M",
    "GEOMETRY_TYPES",
    "LinkSpheres",
    "Shape",
    "Sphere",
    "SphereModel",
    "build_sphere_model",
    "chain_spheres",
    "moving_links",
    "read_link_shapes",
    "sample_surface",
]

DEFAULT_OVERSHOOT_M = 0.02
GEOMETRY_TYPES = ("box", "cylinder", "sphere", "capsule", "mesh")
PRISM_SIDES = 32
SAMPLES_PER_SHAPE = 2000
#: A surface point counts as inside a sphere within this tolerance [m] (float rounding).
CONTAIN_TOL_M = 1e-9
_SEED = 20261216


@dataclass(frozen=True)
class Shape:
    """One collision (or visual) element of a link, in the link frame.

    ``params``: box (sx, sy, sz); cylinder and capsule (radius, length); sphere (radius,);
    mesh (). ``rotation`` (3, 3) and ``origin`` (3,) m map element to link coordinates.
    ``mesh_vertices`` (m, 3) and ``mesh_faces`` (f, 3) are in link coordinates (mesh only).
    """

    link: str
    kind: str
    source: Source
    index: int  # which <collision>/<visual> element of the link, from 0
    params: tuple[float, ...]
    rotation: FloatArray
    origin: FloatArray
    mesh_file: str | None = None
    mesh_vertices: FloatArray | None = None
    mesh_faces: NDArray[np.intp] | None = None

    @property
    def label(self) -> str:
        return f"{self.link} <{self.source}>[{self.index}] {self.kind}"


@dataclass(frozen=True)
class Sphere:
    """A sphere fixed in a link's frame: centre (3,) m in the link frame, radius m."""

    link: str
    center: FloatArray
    radius_m: float
    overshoot_m: float  # R - rho of its slab (see the module docstring)


@dataclass(frozen=True)
class LinkSpheres:
    """The spheres of one moving link and where its geometry came from."""

    link: str
    source: Source  # "visual": the link has no <collision> element
    shapes: tuple[str, ...]  # Shape.label of each shape covered
    spheres: tuple[Sphere, ...]
    max_overshoot_m: float  # largest radial overshoot among its spheres
    end_bulge_m: float  # largest reach beyond a chain's end face along its axis
    samples_checked: int  # surface points verified inside the spheres


@dataclass(frozen=True)
class SphereModel:
    """All moving links' spheres. ``links_without_geometry``: moving links with neither
    collision nor visual geometry (nothing to protect there)."""

    urdf: Path
    overshoot_m: float
    links: tuple[LinkSpheres, ...]
    links_without_geometry: tuple[str, ...]
    mesh_reader: str
    #: ``<link>.s<k>`` of spheres that never move (on the axis of every joint moving them):
    #: set by the cell builder, which does not make them control points.
    fixed_spheres: tuple[str, ...] = ()
    #: (``<link>.s<k>``, speed bound m/s) of spheres the robot moves slower than
    #: ``model.build.SLOW_SPHERE_SPEED_M_S`` (quasi-fixed): no control points either.
    slow_spheres: tuple[tuple[str, float], ...] = ()

    @property
    def spheres(self) -> tuple[Sphere, ...]:
        return tuple(s for link in self.links for s in link.spheres)

    @property
    def visual_fallback_links(self) -> tuple[str, ...]:
        return tuple(link.link for link in self.links if link.source == "visual")


# -- URDF ---------------------------------------------------------------------------------


def _parse(urdf: Path) -> ET.Element:
    try:
        return ET.parse(urdf).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"{urdf}: cannot read the URDF: {exc}") from None


def moving_links(urdf: Path, actuated: Iterable[str]) -> tuple[str, ...]:
    """Links that move when the ``actuated`` joints move (downstream of one), in URDF order."""
    root = _parse(urdf)
    actuated = set(actuated)
    children: dict[str, list[tuple[str, bool]]] = {}
    has_parent: set[str] = set()
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            raise ModelError(f"{urdf}: joint {joint.get('name')!r} needs <parent> and <child>")
        moves = joint.get("name") in actuated and joint.get("type") != "fixed"
        children.setdefault(str(parent.get("link")), []).append((str(child.get("link")), moves))
        has_parent.add(str(child.get("link")))
    names = [str(link.get("name")) for link in root.findall("link")]
    moving: set[str] = set()
    stack = [(name, False) for name in names if name not in has_parent]
    while stack:
        name, moves = stack.pop()
        if moves:
            moving.add(name)
        stack.extend((c, moves or m) for c, m in children.get(name, []))
    return tuple(name for name in names if name in moving)


def _floats(text: str | None, n: int, what: str, default: str | None = None) -> list[float]:
    raw = text if text is not None else default
    if raw is None:
        raise ModelError(f"{what}: missing")
    try:
        values = [float(x) for x in raw.split()]
    except ValueError:
        raise ModelError(f"{what}: expected {n} numbers, got {raw!r}") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise ModelError(f"{what}: expected {n} finite numbers, got {raw!r}")
    return values


def _rpy(r: float, p: float, y: float) -> FloatArray:
    """URDF rpy: R = Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y),
                              math.sin(y))  # fmt: skip
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _resolve_mesh(filename: str, urdf: Path) -> Path:
    rest = filename
    for prefix in ("package://", "file://"):
        if rest.startswith(prefix):
            rest = rest[len(prefix) :]
    candidates = [Path(rest)] if Path(rest).is_absolute() else []
    base = urdf.parent
    for folder in (base, *list(base.parents)[:3]):
        candidates.append(folder / rest)
        if filename.startswith("package://") and "/" in rest:
            candidates.append(folder / rest.split("/", 1)[1])  # without the package name
    for path in candidates:
        if path.is_file():
            return path
    raise ModelError(f"{urdf}: mesh {filename!r} not found (looked beside the URDF)")


def _load_mesh(path: Path, what: str) -> tuple[FloatArray, NDArray[np.intp]]:
    import trimesh  # a maintained mesh reader (STL, OBJ, DAE, ...)

    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        raise ModelError(f"{what}: cannot read mesh {path}: {exc}") from None
    vertices = np.asarray(getattr(mesh, "vertices", np.empty((0, 3))), dtype=np.float64)
    faces = np.asarray(getattr(mesh, "faces", np.empty((0, 3))), dtype=np.intp)
    if vertices.ndim != 2 or vertices.shape[0] < 1 or not np.all(np.isfinite(vertices)):
        raise ModelError(f"{what}: mesh {path} has no finite vertices")
    return vertices, faces.reshape(-1, 3)


def read_link_shapes(urdf: Path, links: Iterable[str]) -> dict[str, tuple[Source, list[Shape]]]:
    """The shapes of each named link: its <collision> elements, else its <visual> elements.

    Raises ModelError naming the URDF, the link and the element for an unknown geometry
    type, missing or non-positive dimensions, or a mesh that cannot be found or read."""
    root = _parse(urdf)
    by_name = {str(el.get("name")): el for el in root.findall("link")}
    out: dict[str, tuple[Source, list[Shape]]] = {}
    for name in links:
        el = by_name.get(name)
        if el is None:
            raise ModelError(f"{urdf}: no link named {name!r}")
        source: Source = "collision" if el.findall("collision") else "visual"
        shapes = [_shape(urdf, name, source, i, item) for i, item in enumerate(el.findall(source))]
        out[name] = (source, shapes)
    return out


def _shape(urdf: Path, link: str, source: Source, i: int, item: ET.Element) -> Shape:
    what = f"{urdf}: link {link!r} <{source}>[{i}]"
    origin_el = item.find("origin")
    xyz = _floats(None if origin_el is None else origin_el.get("xyz"), 3, f"{what} origin xyz",
                  "0 0 0")  # fmt: skip
    rpy = _floats(None if origin_el is None else origin_el.get("rpy"), 3, f"{what} origin rpy",
                  "0 0 0")  # fmt: skip
    rotation, origin = _rpy(*rpy), np.asarray(xyz)
    geometry = item.find("geometry")
    kinds = [] if geometry is None else list(geometry)
    if len(kinds) != 1:
        raise ModelError(f"{what}: expected one geometry of {', '.join(GEOMETRY_TYPES)}")
    g = kinds[0]
    if g.tag not in GEOMETRY_TYPES:
        raise ModelError(
            f"{what}: unknown geometry <{g.tag}>; expected one of {', '.join(GEOMETRY_TYPES)}"
        )
    if g.tag == "mesh":
        filename = g.get("filename")
        if not filename:
            raise ModelError(f"{what}: <mesh> needs a filename")
        scale = np.asarray(_floats(g.get("scale"), 3, f"{what} mesh scale", "1 1 1"))
        path = _resolve_mesh(filename, urdf)
        vertices, faces = _load_mesh(path, what)
        linked = (vertices * scale) @ rotation.T + origin
        return Shape(link, "mesh", source, i, (), rotation, origin, str(path), linked, faces)
    names = {"box": ("size",), "sphere": ("radius",)}.get(g.tag, ("radius", "length"))
    params: list[float] = []
    for key in names:
        n = 3 if key == "size" else 1
        params += _floats(g.get(key), n, f"{what} <{g.tag}> {key}")
    if any(v <= 0 for v in params):
        raise ModelError(f"{what}: <{g.tag}> dimensions must be > 0 m, got {params}")
    return Shape(link, g.tag, source, i, tuple(params), rotation, origin)


# -- polytopes, axes and surface samples --------------------------------------------------


def _unit_sphere_polytope(n: int = 162) -> FloatArray:
    """Vertices of a polytope whose faces are all at distance >= 1 from the origin."""
    k = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * k / n)
    theta = math.pi * (1 + 5**0.5) * k
    pts = np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)])
    from scipy.spatial import ConvexHull  # ~0.25 s to import: only for link spheres

    inradius = float(np.min(-ConvexHull(pts).equations[:, 3]))
    out: FloatArray = pts / inradius
    return out


def _polytope(shape: Shape) -> tuple[FloatArray, FloatArray]:
    """(m, 3) vertices of a convex polytope containing the shape, link frame, and the chain
    axis (3,) unit vector."""
    R, o = shape.rotation, shape.origin
    if shape.kind == "mesh":
        assert shape.mesh_vertices is not None
        v = shape.mesh_vertices
        centred = v - v.mean(axis=0)
        _, vecs = np.linalg.eigh(centred.T @ centred)
        return v, vecs[:, -1]
    if shape.kind == "box":
        half = np.asarray(shape.params) / 2
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return (corners * half) @ R.T + o, R[:, int(np.argmax(half))]
    r, length = shape.params[0], shape.params[1]
    if shape.kind == "cylinder":
        a = 2 * math.pi * np.arange(PRISM_SIDES) / PRISM_SIDES
        rc = r / math.cos(math.pi / PRISM_SIDES)
        ring = np.column_stack([rc * np.cos(a), rc * np.sin(a)])
        local = np.vstack([np.column_stack([ring, np.full(PRISM_SIDES, z)]) for z in
                           (-length / 2, length / 2)])  # fmt: skip
    else:  # capsule: the hull of two circumscribed polyhedral spheres
        ball = r * _unit_sphere_polytope()
        shift = np.array([0.0, 0.0, length / 2])
        local = np.vstack([ball - shift, ball + shift])
    return local @ R.T + o, R[:, 2]


def sample_surface(shape: Shape, n: int, rng: np.random.Generator) -> FloatArray:
    """(n, 3) points on the shape's true surface, link frame (mesh: its triangles and every
    vertex, so the result may be longer than n)."""
    R, o = shape.rotation, shape.origin
    if shape.kind == "mesh":
        assert shape.mesh_vertices is not None and shape.mesh_faces is not None
        v, f = shape.mesh_vertices, shape.mesh_faces
        if len(f) == 0:
            return v.copy()
        tri = v[f]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        p = area / area.sum() if area.sum() > 0 else None
        pick = rng.choice(len(f), size=n, p=p)
        u, w = rng.random(n), rng.random(n)
        flip = u + w > 1
        u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
        t = tri[pick]
        pts = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + w[:, None] * (t[:, 2] - t[:, 0])
        return np.vstack([pts, v])
    if shape.kind == "box":
        half = np.asarray(shape.params) / 2
        local = rng.uniform(-1, 1, (n, 3)) * half
        axis = rng.integers(0, 3, n)
        local[np.arange(n), axis] = np.where(rng.random(n) < 0.5, -1, 1) * half[axis]
        local = np.vstack([local, [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                                   for sz in (-1, 1)] * half])  # fmt: skip
    elif shape.kind == "sphere":
        d = rng.normal(size=(n, 3))
        local = shape.params[0] * d / np.linalg.norm(d, axis=1, keepdims=True)
    else:
        r, length = shape.params[0], shape.params[1]
        a = rng.uniform(0, 2 * math.pi, n)
        if shape.kind == "cylinder":
            z = rng.uniform(-length / 2, length / 2, n)
            rad = np.full(n, r)
            caps = rng.random(n) < 0.3  # end disks, and their rims
            z[caps] = np.where(rng.random(int(caps.sum())) < 0.5, -length / 2, length / 2)
            rad[caps] = r * np.sqrt(rng.random(int(caps.sum())))
            rad[: n // 10] = r
            local = np.column_stack([rad * np.cos(a), rad * np.sin(a), z])
        else:
            d = rng.normal(size=(n, 3))
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            side = rng.random(n) < 0.5
            z = np.where(d[:, 2] >= 0, length / 2, -length / 2)
            local = r * d + np.column_stack([np.zeros((n, 2)), z])
            zs = rng.uniform(-length / 2, length / 2, n)
            local[side] = np.column_stack([r * np.cos(a), r * np.sin(a), zs])[side]
    return np.asarray(local @ R.T + o, dtype=np.float64)


# -- the chain ----------------------------------------------------------------------------


def _edges(points: FloatArray) -> tuple[FloatArray, NDArray[np.intp]]:
    """Hull vertices (m, 3) and hull edges (e, 2) indices; all pairs for a flat point set."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        v = np.unique(points, axis=0)
        i, j = np.triu_indices(len(v), 1)
        return v, np.column_stack([i, j])
    index = {int(k): n for n, k in enumerate(hull.vertices)}
    pairs = set()
    for a, b, c in hull.simplices:
        for x, y in ((a, b), (b, c), (a, c)):
            pairs.add((min(index[int(x)], index[int(y)]), max(index[int(x)], index[int(y)])))
    return points[hull.vertices], np.array(sorted(pairs), dtype=np.intp).reshape(-1, 2)


class _Chain:
    """Slab pieces of one polytope along one axis (coordinates in the axis frame)."""

    def __init__(self, vertices: FloatArray, axis: FloatArray) -> None:
        axis = axis / np.linalg.norm(axis)
        helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
        e1 = np.cross(axis, helper)
        e1 /= np.linalg.norm(e1)
        self.frame = np.column_stack([axis, e1, np.cross(axis, e1)])  # (3, 3) link <- chain
        v, edges = _edges(vertices)
        self.local = v @ self.frame  # (m, 3): t, x, y
        self.edges = edges
        self.t_min = float(self.local[:, 0].min())
        self.t_max = float(self.local[:, 0].max())

    def piece(self, lo: float, hi: float) -> FloatArray:
        """(k, 3) points whose hull is the polytope's piece with lo <= t <= hi."""
        p = self.local
        t = p[:, 0]
        keep = [p[(t >= lo) & (t <= hi)]]
        a, b = p[self.edges[:, 0]], p[self.edges[:, 1]]
        for plane in (lo, hi):
            ta, tb = a[:, 0], b[:, 0]
            cross = (ta - plane) * (tb - plane) < 0
            s = (plane - ta[cross]) / (tb[cross] - ta[cross])
            hit = a[cross] + s[:, None] * (b[cross] - a[cross])
            hit[:, 0] = plane
            keep.append(hit)
        return np.vstack(keep)

    @staticmethod
    def ball(pts: FloatArray, lo: float, hi: float) -> tuple[FloatArray, float, float]:
        """Centre (3,) (chain frame), radius R and radial overshoot R - rho of a sphere that
        holds ``pts``: centre across the axis at the middle of their extent, along the axis
        where the farthest point is nearest (ternary search; R is then computed exactly)."""
        cx = 0.5 * (pts[:, 1].min() + pts[:, 1].max())
        cy = 0.5 * (pts[:, 2].min() + pts[:, 2].max())
        perp2 = (pts[:, 1] - cx) ** 2 + (pts[:, 2] - cy) ** 2
        a, b = lo, hi
        for _ in range(60):
            m1, m2 = a + (b - a) / 3, b - (b - a) / 3
            f1 = np.max((pts[:, 0] - m1) ** 2 + perp2)
            f2 = np.max((pts[:, 0] - m2) ** 2 + perp2)
            if f1 <= f2:
                b = m2
            else:
                a = m1
        ct = 0.5 * (a + b)
        radius = float(np.sqrt(np.max((pts[:, 0] - ct) ** 2 + perp2))) + CONTAIN_TOL_M
        rho = float(np.sqrt(np.max(perp2)))
        return np.array([ct, cx, cy]), radius, radius - rho


def chain_spheres(
    vertices: FloatArray, axis: FloatArray, overshoot_m: float
) -> list[tuple[FloatArray, float, float]]:
    """Fewest greedy slabs along ``axis`` whose spheres hold the polytope ``vertices`` (m, 3)
    with radial overshoot <= ``overshoot_m``: a list of (centre (3,) link frame, R m,
    overshoot m). A slab shorter than 0.1 mm that still overshoots is kept as is (its
    overshoot is reported, never hidden)."""
    chain = _Chain(vertices, axis)
    lo, end = chain.t_min, chain.t_max
    min_len = max(1e-4, 1e-3 * (end - lo))
    out = []

    def fits(a: float, b: float) -> bool:
        return chain.ball(chain.piece(a, b), a, b)[2] <= overshoot_m

    while True:
        if end - lo <= min_len or fits(lo, end):
            hi = end
        else:
            good, bad = lo + min_len, end
            if fits(lo, good):
                for _ in range(40):
                    if bad - good <= 1e-6:
                        break
                    mid = 0.5 * (good + bad)
                    good, bad = (mid, bad) if fits(lo, mid) else (good, mid)
            hi = good
        centre, radius, over = chain.ball(chain.piece(lo, hi), lo, hi)
        out.append((chain.frame @ centre, radius, over))
        if hi >= end:
            return out
        lo = hi


def build_sphere_model(
    urdf: Path | str, actuated_joints: Iterable[str], overshoot_m: float = DEFAULT_OVERSHOOT_M
) -> SphereModel:
    """Spheres containing every moving link's geometry, verified by surface sampling.

    Args:
        urdf: the robot's URDF; meshes are resolved beside it (``package://`` too).
        actuated_joints: the joints that move (links downstream of one get spheres).
        overshoot_m: the largest radial overshoot R - rho of a sphere, m, > 0.

    Raises:
        ModelError: bad overshoot, an unreadable URDF or mesh, an unknown geometry type, or
            a sampled surface point outside every sphere (a bug: never expected).
    """
    urdf = Path(urdf)
    if not (math.isfinite(overshoot_m) and overshoot_m > 0):
        raise ModelError(f"the sphere overshoot must be finite and > 0 m, got {overshoot_m}")
    import trimesh

    links = moving_links(urdf, actuated_joints)
    shapes = read_link_shapes(urdf, links)
    rng = np.random.default_rng(_SEED)
    out: list[LinkSpheres] = []
    empty: list[str] = []
    for name in links:
        source, items = shapes[name]
        if not items:
            empty.append(name)
            continue
        spheres: list[Sphere] = []
        bulge = 0.0
        checked = 0
        for shape in items:
            if shape.kind == "sphere":
                made = [(shape.origin.copy(), shape.params[0] + CONTAIN_TOL_M, 0.0)]
            else:
                vertices, axis = _polytope(shape)
                made = chain_spheres(vertices, axis, overshoot_m)
                t = vertices @ axis
                for centre, radius, _ in (made[0], made[-1]):
                    ct = float(centre @ axis)
                    reach = max(ct + radius - t.max(), t.min() - (ct - radius))
                    bulge = max(bulge, reach)
            mine = [Sphere(name, c, float(r), float(o)) for c, r, o in made]
            pts = sample_surface(shape, SAMPLES_PER_SHAPE, rng)
            centres = np.array([s.center for s in mine])
            radii = np.array([s.radius_m for s in mine])
            gap = np.linalg.norm(pts[:, None, :] - centres[None], axis=2) - radii[None]
            outside = int(np.sum(np.min(gap, axis=1) > CONTAIN_TOL_M))
            if outside:
                raise ModelError(
                    f"{urdf}: {shape.label}: {outside} of {len(pts)} sampled surface points "
                    f"lie outside its {len(mine)} spheres (largest gap "
                    f"{float(np.max(np.min(gap, axis=1))):.3g} m); please report this"
                )
            checked += len(pts)
            spheres += mine
        out.append(
            LinkSpheres(
                link=name,
                source=source,
                shapes=tuple(s.label for s in items),
                spheres=tuple(spheres),
                max_overshoot_m=max(s.overshoot_m for s in spheres),
                end_bulge_m=float(bulge),
                samples_checked=checked,
            )
        )
    return SphereModel(
        urdf=urdf,
        overshoot_m=float(overshoot_m),
        links=tuple(out),
        links_without_geometry=tuple(empty),
        mesh_reader=f"trimesh {trimesh.__version__}",
    )
