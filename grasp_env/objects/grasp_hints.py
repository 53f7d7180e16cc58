"""Known-good vertical grasps of an object, from its convex pieces.

An object's grasps are :class:`GraspHint` s in its own frame. The paper's objects name
their grasp spots by hand (:func:`grasps_at`); scans and user meshes get them from the
geometry (:func:`derive_grasps`). Either way :func:`evaluate_grasps` checks a spot against
the robot's hand (a :class:`grasp_env.hand.HandGeometry`: every function here takes
``hand=``, None meaning the default robot's) and computes the grasp's height
and opening: pad centres sit :data:`~grasp_env.gripper.GRASP_DEPTH` below the highest
surface between the jaws, never lower than the gripper's ``pad_floor`` above the table,
the rule the grasp script follows.

Every grasp is then checked against collision on the way down (:func:`grasp_clearance`:
the open pads and the palm, as the reference rectangle opens them, swept from above to
the grasp height, must clear the hulls) and the grasps are put best first
(:func:`rank_grasps`). Where no grasp across the whole object clears the jaws safely
(a cup as wide as the jaws' opening), grasps on a part of it are derived too: one wall
of a rim, a handle (:func:`part_grasps`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import shapely
from scipy.spatial import ConvexHull

from grasp_env.geometry.rectangles import wrap_angle
from grasp_env.hand import CENTRAL_STRIP, HandGeometry, strip_percentile, strip_points
from grasp_env.hand_mjcf import reference_hand
from grasp_env.objects.meshes import hull_mesh, mass_properties

MIN_CONTACT_HEIGHT = 0.004  # object material the pads must cover vertically
HINT_POINT_SPACING = 0.004  # surface sampling of the hulls for grasp analysis
REFERENCE_CLEARANCE = 0.02  # reference rectangles open this much wider than the object
# ... but stay this much inside the jaws' full opening.
REFERENCE_OPENING_MARGIN = 0.005
# A grasp whose gripper passes closer than this to the object counts as a collision: it
# absorbs depth noise, the camera's perspective on the rectangle and settling.
COLLISION_MARGIN = 0.003
# Grasps clearing the object by this much are "safe" and ranked before tighter ones: the
# nominal clearance of a reference rectangle is 1.5 cm, jaws wide open leave less.
SAFE_CLEARANCE = 0.01
# A hand other than the catalogue's with fewer fitting catalogue grasps than this gets its own.
MIN_HAND_GRASPS = 2
HEIGHTMAP_SPACING = 0.002  # grid of the top-down height map part grasps are searched on
PART_STATION_SPACING = 0.008  # part grasps are tried at grid points this far apart ...
PART_SEPARATION = 0.025  # ... and those kept lie at least this far from each other
PART_GRASPS = 8  # at most this many part grasps per object
# Where a pad first touches a part, the part's face may slant this much from the pad's
# (over 8 mm either side along it, less a map cell for the map's jaggies): a slanted
# face (a big box's corner, closed on diagonally) squeezes out of the jaws, friction
# being about 1. A cup's wall slants ~30 deg at the pad's ends.
PART_FACE_SLOPE = np.tan(np.deg2rad(35.0))
FACE_REACH = 0.008


@dataclass(frozen=True, eq=False)
class GraspHint:
    """A known-good grasp in the object's frame.

    Attributes
    ----------
    position : (3,) metres, the point between the pad centres at grasp time.
    yaw : closing direction in the object's xy plane, radians from +x.
    opening : object width between the pads at that grasp (m), without clearance.
    """

    position: np.ndarray
    yaw: float
    opening: float


def _hand(hand: HandGeometry | None) -> HandGeometry:
    """``hand``, or the default robot's where None."""
    if hand is None:
        return reference_hand()
    return hand


def max_hint_opening(hand: HandGeometry | None = None) -> float:
    """The widest object a grasp hint may close on: the jaws' opening less the script's
    margin (it opens the jaws that much wider than the grasp asks)."""
    hand = _hand(hand)
    return hand.max_opening - hand.opening_margin


def reference_opening(opening, hand: HandGeometry | None = None):
    """Width of the reference rectangle of a grasp on an ``opening`` wide object (m)."""
    widest = _hand(hand).max_opening - REFERENCE_OPENING_MARGIN
    return np.minimum(np.asarray(opening) + REFERENCE_CLEARANCE, widest)


def jaw_half_opening(opening, hand: HandGeometry | None = None):
    """How far each pad's inner face stands from the grasp centre while the script
    descends on that rectangle: its width plus the script's margin, within the jaws."""
    hand = _hand(hand)
    return hand.half_opening(reference_opening(opening, hand))


def footprint_of(hulls) -> shapely.Geometry:
    """The union of the hulls' xy projections (a shapely geometry)."""
    return shapely.union_all([shapely.MultiPoint(h[:, :2]).convex_hull for h in hulls])


def surface_points(hulls, spacing: float = HINT_POINT_SPACING) -> np.ndarray:
    """Points covering every hull's surface about ``spacing`` apart, shape ``(n, 3)``.

    Each triangle gets a barycentric lattice fine enough for its longest edge;
    the union is thinned to one point per cell of a ``spacing / 2`` grid.
    """
    points = []
    for hull in hulls:
        piece = hull_mesh(hull)
        triangles = piece.vertices[piece.faces]  # (f, 3, 3)
        longest = np.linalg.norm(triangles - np.roll(triangles, 1, axis=1), axis=2).max(axis=1)
        divisions = np.clip(np.ceil(longest / spacing), 1, 32).astype(int)
        for n in np.unique(divisions):
            i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
            keep = i + j <= n
            bary = np.column_stack([i[keep], j[keep], n - i[keep] - j[keep]]) / n
            chosen = triangles[divisions == n]
            points.append(np.einsum("lk,fkd->fld", bary, chosen).reshape(-1, 3))
    points = np.concatenate(points)
    cells = np.floor(points / (spacing / 2)).astype(np.int64)
    cells -= cells.min(axis=0)
    span = cells.max(axis=0) + 1
    flat = (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]  # one int per cell
    _, first = np.unique(flat, return_index=True)
    return points[np.sort(first)]


# -- exact geometry of the hulls seen from above -------------------------------------------


class _Solid:
    """The hulls prepared for exact queries by vertical lines and columns.

    A column coming down from above meets the object iff the object's top surface
    somewhere under it lies above the column's bottom, so the top surface
    (:meth:`top_heights`) and the pieces' parts above a height (:meth:`slices`) answer
    every question the descending gripper asks.
    """

    def __init__(self, hulls):
        vertices, owners, edges, self.pieces = [], [], [], []
        offset = 0
        for k, hull in enumerate(hulls):
            points = np.asarray(hull, dtype=np.float64)
            qhull = ConvexHull(points)
            tri = qhull.simplices
            pairs = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), 1)
            edges.append(np.unique(pairs, axis=0) + offset)
            # Inside: a . p + d <= 0 for every facet. On a vertical line through xy that is
            # z <= g . xy + h under the upward facets, z >= g . xy + h over the downward
            # ones and a . xy + d <= 0 for the walls.
            normal, d = qhull.equations[:, :3], qhull.equations[:, 3]
            up, down = normal[:, 2] > 1e-9, normal[:, 2] < -1e-9
            wall = ~(up | down)
            lines = [(-normal[m, :2] / normal[m, 2:], -d[m] / normal[m, 2]) for m in (up, down)]
            bounds = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
            self.pieces.append((*bounds, *lines, (normal[wall, :2], d[wall])))
            vertices.append(points)
            owners.append(np.full(len(points), k))
            offset += len(points)
        self.hulls = tuple(hulls)
        self.vertices = np.concatenate(vertices)
        self.owner = np.concatenate(owners)
        self.edges = np.concatenate(edges)

    @functools.cached_property
    def com(self) -> np.ndarray:
        """Centre of mass at uniform density."""
        return mass_properties(self.hulls, 1.0)[1]

    def top_heights(self, xy: np.ndarray) -> np.ndarray:
        """Height of the highest object point above each ``(m, 2)`` point; 0 (the table)
        where there is none."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        top = np.zeros(len(xy))
        for low, high, (g_up, h_up), (g_down, h_down), (a_wall, d_wall) in self.pieces:
            chosen = np.flatnonzero(np.all((xy >= low) & (xy <= high), axis=1))
            if not len(chosen):
                continue
            p = xy[chosen]
            upper = (p @ g_up.T + h_up).min(axis=1)
            inside = upper >= (p @ g_down.T + h_down).max(axis=1, initial=-np.inf)
            if len(d_wall):
                inside &= (p @ a_wall.T + d_wall).max(axis=1) <= 1e-9
            top[chosen] = np.maximum(top[chosen], np.where(inside, upper, 0.0))
        return top

    def slices(self, z: float) -> np.ndarray:
        """The xy projections of the pieces' parts at or above height ``z`` (shapely
        geometries, one per piece reaching that high)."""
        v = self.vertices
        a, b = v[self.edges[:, 0]], v[self.edges[:, 1]]
        crossing = (a[:, 2] - z) * (b[:, 2] - z) < 0
        t = (z - a[crossing, 2]) / (b[crossing, 2] - a[crossing, 2])
        cut = a[crossing, :2] + t[:, None] * (b[crossing, :2] - a[crossing, :2])
        above = v[:, 2] >= z
        xy = np.concatenate([v[above, :2], cut])
        if not len(xy):
            return np.empty(0, dtype=object)
        owner = np.concatenate([self.owner[above], self.owner[self.edges[crossing, 0]]])
        _, owner = np.unique(owner, return_inverse=True)
        order = np.argsort(owner, kind="stable")
        return shapely.convex_hull(shapely.multipoints(xy[order], indices=owner[order]))


def _axes(yaw):
    closing = np.array([np.cos(yaw), np.sin(yaw)])
    return closing, np.array([-closing[1], closing[0]])


def _seen_surface(solid: _Solid, xy, yaw: float, opening: float,
                  hand: HandGeometry | None = None) -> float:
    """The surface height the grasp script reads under the grasp's reference rectangle:
    the same percentile of the same central strip (see :mod:`grasp_env.geometry.grasp_pose`),
    the camera looking straight down."""
    closing, _ = _axes(yaw)
    hand = _hand(hand)
    points = strip_points(np.asarray(xy)[:2], closing, float(reference_opening(opening, hand)),
                          hand.pad_length)
    return float(strip_percentile(solid.top_heights(points)))


def seen_surface_height(hulls, hint: GraspHint, hand: HandGeometry | None = None) -> float:
    """Height (object frame) of the surface the grasp script will read under the hint's
    reference rectangle, with the camera straight above: the top the pads are placed
    :data:`~grasp_env.gripper.GRASP_DEPTH` below. A cup's rim grasp sees the rim, a grasp
    across the whole cup sees its inside bottom, not the rim between the jaws."""
    return seen_surface_heights(hulls, [hint], hand)[0]


def seen_surface_heights(hulls, hints, hand: HandGeometry | None = None) -> tuple[float, ...]:
    """:func:`seen_surface_height` of every hint, the hulls' geometry built once."""
    solid = hulls if isinstance(hulls, _Solid) else _Solid(hulls)
    return tuple(_seen_surface(solid, h.position[:2], h.yaw, h.opening, hand) for h in hints)


def _column_clearance(solid: _Solid, xy, yaw: float, half_open: float, pad_z: float,
                      hand: HandGeometry | None = None) -> float:
    """Horizontal gap between the object and the pads' and palm's columns (from above
    down to their bottoms with the TCP at ``pad_z``); 0 where they meet."""
    gripper = _hand(hand)
    palm_z, palm_half = gripper.palm_height, np.asarray(gripper.palm_half_size)
    closing, across = _axes(yaw)
    corners = np.array([[0, -1], [1, -1], [1, 1], [0, 1]], dtype=np.float64)

    def box(u0, u1, half_v):
        uv = np.column_stack([u0 + (u1 - u0) * corners[:, 0], half_v * corners[:, 1]])
        return shapely.Polygon(np.asarray(xy)[:2] + uv[:, :1] * closing + uv[:, 1:] * across)

    pad_v = gripper.pad_length / 2
    pads = [box(half_open, half_open + gripper.pad_thickness, pad_v),
            box(-half_open, -half_open - gripper.pad_thickness, pad_v)]
    palm = box(-palm_half[0], palm_half[0], palm_half[1])
    gap = np.inf
    for parts, bottom in ((pads, pad_z - gripper.pad_height / 2),
                          ([palm], pad_z + palm_z - palm_half[2])):
        pieces = solid.slices(bottom)
        if len(pieces):
            gap = min(gap, float(shapely.distance(np.array(parts)[:, None], pieces).min()))
    return gap


def _clearance(solid: _Solid, hint: GraspHint, hand: HandGeometry | None = None) -> float:
    gripper = _hand(hand)
    xy, yaw = hint.position[:2], hint.yaw
    seen = gripper.grasp_height(_seen_surface(solid, xy, yaw, hint.opening, gripper))
    half_open = float(jaw_half_opening(hint.opening, gripper))
    # Both heights: the hint's own, and where the script's depth rule will put the pads.
    return min(_column_clearance(solid, xy, yaw, half_open, z, gripper)
               for z in {float(hint.position[2]), float(seen)})


def grasp_clearance(hulls, hint: GraspHint, hand: HandGeometry | None = None) -> float:
    """How far (m, horizontally) the gripper passes from the object on the way down.

    The pads stand open as the grasp's reference rectangle opens them (the object's
    width plus :data:`REFERENCE_CLEARANCE` plus the script's margin, within the jaws);
    their boxes swept from above down to the grasp height, and the palm's box
    (``HandGeometry.palm_half_size``) swept down to where it stands at the grasp height,
    are compared with the hulls. The grasp height is the hint's and the one the grasp script's
    depth rule reads under the rectangle (camera straight above); the smaller clearance
    counts. 0 means they meet.
    """
    return _clearance(_Solid(hulls), hint, hand)


def rank_grasps(hulls, hints, hand: HandGeometry | None = None) -> tuple[GraspHint, ...]:
    """The grasps that clear the object by :data:`COLLISION_MARGIN`, best first.

    Best first: grasps clearing the object by at least :data:`SAFE_CLEARANCE` (room for
    the rectangle's pose error on the way down, see :func:`grasp_clearance`) come first,
    in their given order: the designer's for the paper objects; for derived grasps,
    whole-object stations nearest the footprint's middle first, then part grasps with the
    least torque about the closing axis. The tighter grasps follow, most clearance first.
    """
    solid = hulls if isinstance(hulls, _Solid) else _Solid(hulls)
    return _ranked([(hint, _clearance(solid, hint, hand)) for hint in hints])


def hand_grasps(model, hand: HandGeometry | None = None) -> tuple[GraspHint, ...]:
    """An object's catalogue grasps (``model.grasps``, planned for the default robot's hand)
    as ``hand`` can make them: the default hand's are returned as they are; another hand's
    keeps those that fit its jaws (:func:`max_hint_opening`) and clear the object with its
    pads and palm, ranked again (:func:`rank_grasps`), and where fewer than
    :data:`MIN_HAND_GRASPS` do, adds the grasps derived for it (:func:`derive_grasps`), so
    every object the hand can hold has references. Computed once per model and hand."""
    hand = _hand(hand)
    if hand == reference_hand():
        return model.grasps
    return _hand_grasps(model, hand)


@functools.lru_cache(maxsize=256)
def _hand_grasps(model, hand: HandGeometry) -> tuple[GraspHint, ...]:
    fitting = [hint for hint in model.grasps if hint.opening < max_hint_opening(hand)]
    ranked = rank_grasps(model.hulls, fitting, hand)
    if len(ranked) < MIN_HAND_GRASPS:
        # Planned for a wider hand, the catalogue's grasps all close across the object;
        # a narrower hand may still hold it across a narrower side or by a part.
        ranked = ranked + derive_grasps(model.hulls, hand=hand)
    return ranked


def _ranked(scored) -> tuple[GraspHint, ...]:
    """:func:`rank_grasps` of ``(hint, clearance)`` pairs."""
    kept = []
    for index, (hint, gap) in enumerate(scored):
        if gap >= COLLISION_MARGIN:
            tight = gap < SAFE_CLEARANCE
            kept.append(((tight, -gap if tight else 0.0, index), hint))
    kept.sort(key=lambda entry: entry[0])
    return tuple(hint for _, hint in kept)


def evaluate_grasps(points: np.ndarray, centre_xy, yaws,
                    hand: HandGeometry | None = None) -> list[GraspHint | None]:
    """Vertical grasps through ``centre_xy`` with closing directions ``yaws``.

    For each yaw: the surface the jaws see is the highest point between the
    open pads; the pads go :data:`~grasp_env.gripper.GRASP_DEPTH` below it (not
    under the gripper's ``pad_floor``). Everything the pads sweep on the way down or
    enclose must fit in :func:`max_hint_opening` and the pads must cover at least
    :data:`MIN_CONTACT_HEIGHT` of material; else that yaw gives ``None``. The
    grasp is re-centred between the outermost contacts.
    """
    gripper = _hand(hand)
    pad_half_length, jaw_clearance = gripper.pad_length / 2, gripper.jaw_clearance
    yaws = np.asarray(yaws, dtype=np.float64)
    closing = np.stack([np.cos(yaws), np.sin(yaws)], axis=1)  # (k, 2)
    across = np.stack([-closing[:, 1], closing[:, 0]], axis=1)
    rel = points[:, :2] - np.asarray(centre_xy, dtype=np.float64)
    along = rel @ closing.T  # (n, k)
    side = rel @ across.T
    z = points[:, 2:3]
    in_band = np.abs(side) <= pad_half_length
    between = in_band & (np.abs(along) <= jaw_clearance)
    top = np.where(between, z, -np.inf).max(axis=0)  # (k,)
    pad_z = gripper.grasp_height(top)  # heights above the table at z = 0
    pad_bottom = pad_z - gripper.pad_height / 2
    # Everything the descending open pads could touch or must enclose.
    swept = in_band & (z >= pad_bottom) & (np.abs(along) <= jaw_clearance + gripper.pad_thickness)
    low = np.where(swept, along, np.inf).min(axis=0)
    high = np.where(swept, along, -np.inf).max(axis=0)
    opening = high - low
    ok = (
        np.isfinite(top)
        & (top - pad_bottom >= MIN_CONTACT_HEIGHT)
        & (opening < max_hint_opening(gripper))
        & np.isfinite(opening)
    )
    hints: list[GraspHint | None] = []
    for k in range(len(yaws)):
        if not ok[k]:
            hints.append(None)
            continue
        xy = np.asarray(centre_xy, dtype=np.float64) + closing[k] * (low[k] + high[k]) / 2
        hints.append(
            GraspHint(
                np.array([xy[0], xy[1], pad_z[k]]), float(wrap_angle(yaws[k])), float(opening[k])
            )
        )
    return hints


def derive_grasps(hulls, *, stations: int = 5, yaw_step_deg: float = 10.0,
                  hand: HandGeometry | None = None) -> tuple[GraspHint, ...]:
    """Grasps from the geometry, collision-checked and best first (:func:`rank_grasps`).

    Across the whole object: stations lie on the footprint's long (principal) axis
    through its centroid, at evenly spaced fractions of its length (centre first); those
    outside the footprint are skipped. At each station the narrowest fitting closing
    direction that clears the object (:func:`grasp_clearance`) is kept. Where the object
    is too wide as a whole (nothing fits across its middle, or nothing clears it by
    :data:`SAFE_CLEARANCE`), :func:`part_grasps` adds grasps on its rim or handle. May
    return ``()`` when nothing fits.
    """
    solid = _Solid(hulls)
    points = surface_points(hulls)
    shape = footprint_of(hulls)
    centroid = np.array(shape.centroid.coords[0])
    xy = points[:, :2] - centroid
    _, _, axes = np.linalg.svd(xy - xy.mean(axis=0), full_matrices=False)
    long_axis = axes[0]
    reach = np.abs(xy @ long_axis).max()
    offsets = np.linspace(-0.7, 0.7, stations) * reach
    offsets = offsets[np.argsort(np.abs(offsets), kind="stable")]
    yaws = np.deg2rad(np.arange(-90.0, 90.0, yaw_step_deg))
    scored, middle_fits = [], False
    for offset in offsets:
        centre = centroid + offset * long_axis
        if not shape.buffer(1e-4).contains(shapely.Point(centre)):
            continue
        candidates = [h for h in evaluate_grasps(points, centre, yaws, hand) if h is not None]
        for hint in sorted(candidates, key=lambda h: h.opening):  # stable: as before on ties
            gap = _clearance(solid, hint, hand)
            if gap >= COLLISION_MARGIN:
                scored.append((hint, gap))
                middle_fits |= offset == offsets[0]  # the station nearest the centre
                break
    if not middle_fits or all(gap < SAFE_CLEARANCE for _, gap in scored):
        scored += part_grasps(solid, with_clearance=True, hand=hand)
    return _ranked(scored)


def part_grasps(hulls, *, yaw_step_deg: float = 15.0, limit: int = PART_GRASPS,
                with_clearance: bool = False, hand: HandGeometry | None = None) -> tuple:
    """Grasps on a part of the object: one wall of a cup's rim, a handle, a flange.

    Searched on the object's top-down height map (cell :data:`HEIGHTMAP_SPACING`): a
    descending column meets the object exactly where the map under it stands above the
    column's bottom. At stations :data:`PART_STATION_SPACING` apart and every
    ``yaw_step_deg``, the profile along the closing axis (the highest point across the
    pads' length) is cut at the pads' bottom; the run of it under the station is the
    part. Its faces must meet the pads squarely (:data:`PART_FACE_SLOPE` where they
    first touch: not a corner closed on diagonally); the pads open around it as
    its reference rectangle opens them and must find nothing else in their way; the
    height is the one the script's depth rule reads under the rectangle. Each station
    keeps its narrowest fit; of those, the ones with the least torque arm (the centre of
    mass's distance from the closing line: gravity about that axis is held by the pads'
    friction alone), then the narrowest, are kept at least :data:`PART_SEPARATION`
    apart, up to ``limit``, if they pass :func:`grasp_clearance`. Unranked
    (:func:`derive_grasps` ranks them with the rest); ``with_clearance`` gives
    ``(hint, clearance)`` pairs.
    """
    solid = hulls if isinstance(hulls, _Solid) else _Solid(hulls)
    gripper = _hand(hand)
    step = HEIGHTMAP_SPACING
    low = solid.vertices[:, :2].min(axis=0)
    shape = np.ceil((solid.vertices[:, :2].max(axis=0) - low) / step).astype(int) + 1
    cells = np.stack(np.meshgrid(*(low[i] + step * np.arange(shape[i]) for i in (0, 1)),
                                 indexing="ij"), axis=-1)
    height_map = solid.top_heights(cells.reshape(-1, 2)).reshape(shape)

    def heights(xy):
        index = np.rint((xy - low) / step).astype(int)
        inside = np.all((index >= 0) & (index < shape), axis=-1)
        index = np.where(inside[..., None], index, 0)
        return np.where(inside, height_map[index[..., 0], index[..., 1]], 0.0)

    pad_half_height = gripper.pad_height / 2
    stride = max(1, round(PART_STATION_SPACING / step))
    stations = cells[::stride, ::stride].reshape(-1, 2)
    # Lower tops cannot fill MIN_CONTACT_HEIGHT of the pads at their floor.
    stations = stations[heights(stations) >= gripper.pad_floor - pad_half_height
                        + MIN_CONTACT_HEIGHT]
    if not len(stations):  # nothing stands tall enough for the pads (a coin, a card)
        return ()
    half_u = int(np.ceil((gripper.jaw_clearance + gripper.pad_thickness + COLLISION_MARGIN)
                         / step)) + 1
    u = step * np.arange(-half_u, half_u + 1)
    v = np.linspace(-0.5, 0.5, round(gripper.pad_length / step) + 1) * gripper.pad_length
    in_strip_v = np.abs(v) <= gripper.pad_length * CENTRAL_STRIP[1] / 2
    middle, columns = half_u, np.arange(len(u))
    k = len(stations)
    best = {"opening": np.full(k, np.inf), "yaw": np.zeros(k), "shift": np.zeros(k),
            "top": np.zeros(k)}
    for yaw in np.deg2rad(np.arange(-90.0, 90.0, yaw_step_deg)):
        closing, across = _axes(yaw)
        samples = heights(stations[:, None, None] + u[:, None, None] * closing
                          + v[None, :, None] * across)  # (k, u, v)
        profile = samples.max(axis=2)
        top = profile[:, middle - 1 : middle + 2].max(axis=1)
        for _ in range(2):  # the height sets the part; the part's rectangle sets the height
            used = top
            bottom = gripper.grasp_height(used) - pad_half_height
            material = profile >= bottom[:, None]
            left = np.where(~material & (columns < middle), columns, -1).max(axis=1)
            right = np.where(~material & (columns > middle), columns, len(u)).min(axis=1)
            lo = u[np.clip(left + 1, 0, len(u) - 1)] - step / 2
            hi = u[np.clip(right - 1, 0, len(u) - 1)] + step / 2
            opening, shift = hi - lo, (lo + hi) / 2
            widths = reference_opening(opening, gripper)
            strip = np.abs(u - shift[:, None]) <= widths[:, None] * (CENTRAL_STRIP[0] / 2)
            top = strip_percentile(samples.reshape(k, -1),
                                     (strip[:, :, None] & in_strip_v).reshape(k, -1))
        # The part's outline as each pad sees it: per row across the pads, the column
        # where that row first (last) meets the part.
        in_run = (columns > left[:, None]) & (columns < right[:, None])
        touching = (samples >= bottom[:, None, None]) & in_run[:, :, None]  # (k, u, v)
        first = np.where(touching, columns[:, None], len(u)).min(axis=1)  # (k, v)
        last = np.where(touching, columns[:, None], -1).max(axis=1)
        slope = np.maximum(_face_slope(first, first < len(u)),
                           _face_slope(-last, last >= 0))
        half_open = jaw_half_opening(opening, gripper)
        off = np.abs(u - shift[:, None])
        in_pads = ((off >= (half_open - COLLISION_MARGIN)[:, None])
                   & (off <= (half_open + gripper.pad_thickness + COLLISION_MARGIN)[:, None]))
        fits = (
            material[:, middle] & (left >= 0) & (right < len(u))
            & (np.abs(shift) + half_open + gripper.pad_thickness + COLLISION_MARGIN < u[-1])
            & (opening < max_hint_opening(gripper))
            & (np.abs(top - used) <= step)  # the script will read the height it was cut at
            & (used - bottom >= MIN_CONTACT_HEIGHT)
            & (slope <= PART_FACE_SLOPE)
            & ~np.any(material & in_pads, axis=1)
        )
        better = fits & (opening < best["opening"])
        for key, value in (("opening", opening), ("yaw", yaw), ("shift", shift), ("top", used)):
            best[key] = np.where(better, value, best[key])
    found = np.isfinite(best["opening"])
    closing = np.stack([np.cos(best["yaw"]), np.sin(best["yaw"])], axis=1)[found]
    centres = stations[found] + best["shift"][found, None] * closing
    offset = solid.com[:2] - centres
    arm = np.abs(closing[:, 0] * offset[:, 1] - closing[:, 1] * offset[:, 0])
    # Arms within a map cell count as equal, so the narrower part decides.
    order = np.lexsort((best["opening"][found], np.round(arm / step)))
    kept = []
    for i in order[: 8 * limit]:  # a few exact checks, not one per station
        if len(kept) == limit:
            break
        if kept and min(np.linalg.norm(h.position[:2] - centres[i]) for h, _ in kept) < (
                PART_SEPARATION):
            continue
        z = float(gripper.grasp_height(best["top"][found][i]))
        hint = GraspHint(np.array([*centres[i], z]), float(wrap_angle(best["yaw"][found][i])),
                         float(best["opening"][found][i]))
        gap = _clearance(solid, hint, gripper)
        if gap >= COLLISION_MARGIN:
            kept.append((hint, gap))
    return tuple(kept) if with_clearance else tuple(hint for hint, _ in kept)


def _face_slope(outline: np.ndarray, present: np.ndarray) -> np.ndarray:
    """How steeply a part's face slants away from a pad where the pad first touches it.

    ``outline`` is, per candidate (rows) and per map row across the pad (columns), the
    part's extent towards the pad in map cells (smaller is nearer); ``present`` marks the
    rows that meet the part. From the touching row nearest the pad's middle, the face is
    followed :data:`FACE_REACH` each way; the steeper side's slope (cells per cell) is
    returned. A side where the part ends sooner does not count: the pad overhangs a
    rounded end there, which it still closes on squarely.
    """
    rows = np.arange(outline.shape[1])
    middle = (outline.shape[1] - 1) / 2
    extreme = np.where(present, outline, np.inf).min(axis=1, keepdims=True)
    nearest = np.where(present & (outline == extreme), np.abs(rows - middle), np.inf)
    contact = nearest.argmin(axis=1)[:, None]
    reach = round(FACE_REACH / HEIGHTMAP_SPACING)
    slope = np.zeros(len(outline))
    for direction in (-1, 1):
        row = contact[:, 0] + direction * reach
        inside = (row >= 0) & (row < len(rows))
        row = np.clip(row, 0, len(rows) - 1)
        followed = inside & present[np.arange(len(outline)), row]
        rise = outline[np.arange(len(outline)), row] - extreme[:, 0] - 1
        slope = np.maximum(slope, np.where(followed, rise / reach, 0.0))
    return slope


def grasps_at(hulls, spots, hand: HandGeometry | None = None) -> tuple[GraspHint, ...]:
    """Hand-picked ``(x, y, yaw)`` grasp spots, with heights and openings from the
    geometry, checked against collision and ranked (:func:`rank_grasps`)."""
    points = surface_points(hulls)
    hints = []
    for x, y, yaw in spots:
        (hint,) = evaluate_grasps(points, (x, y), [yaw], hand)
        if hint is None:
            raise RuntimeError(f"hand-designed grasp at ({x}, {y}, {yaw}) does not fit")
        hints.append(hint)
    ranked = rank_grasps(hulls, hints, hand)
    if len(ranked) < len(hints):
        raise RuntimeError(f"a hand-designed grasp of {spots} meets the object on the way down")
    return ranked


# -- grasps among neighbours (clutter) -----------------------------------------------------


class PlacedObjects:
    """Objects where they lie on the table, for checking a grasp on one of them against all.

    Each object is given as its hulls in the table frame (z up, the table top at z = 0).
    :meth:`seen_surface` is the height the grasp script reads under a rectangle (any object
    may lie under it); :meth:`neighbour_clearance` how far the descending gripper passes
    from the *other* objects (:func:`grasp_clearance` checks a grasp against its own).
    """

    def __init__(self, placed_hulls, hand: HandGeometry | None = None):
        self._hand = _hand(hand)
        self._placed = [tuple(hulls) for hulls in placed_hulls]
        self._everything = _Solid([h for hulls in self._placed for h in hulls])
        self._others: dict[int, _Solid | None] = {}

    def seen_surface(self, xy, yaw: float, opening: float) -> float:
        return _seen_surface(self._everything, xy, yaw, opening, self._hand)

    def neighbour_clearance(self, index: int, xy, yaw: float, opening: float,
                            pad_z: float) -> float:
        """Horizontal gap (m) between the gripper, descending with its pads open for
        ``opening`` until the TCP is at ``pad_z``, and every object but ``index``."""
        if index not in self._others:
            others = [h for i, hulls in enumerate(self._placed) if i != index for h in hulls]
            self._others[index] = _Solid(others) if others else None
        solid = self._others[index]
        if solid is None:
            return np.inf
        return _column_clearance(solid, xy, yaw, float(jaw_half_opening(opening, self._hand)),
                                 pad_z, self._hand)
