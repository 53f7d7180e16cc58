"""Known-good vertical grasps of an object, from its convex pieces.

An object's grasps are :class:`GraspHint` s in its own frame. The paper's objects name
their grasp spots by hand (:func:`grasps_at`); scans and user meshes get them from the
geometry (:func:`derive_grasps`). Either way :func:`evaluate_grasps` checks a spot against
the gripper (:func:`grasp_env.gripper.gripper_geometry`) and computes the grasp's height
and opening: pad centres sit :data:`~grasp_env.gripper.GRASP_DEPTH` below the highest
surface between the jaws, never lower than the gripper's ``pad_floor`` above the table,
the rule the grasp script follows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from grasp_env.geometry.rectangles import wrap_angle
from grasp_env.gripper import OPENING_MARGIN, gripper_geometry
from grasp_env.objects.meshes import hull_mesh

MIN_CONTACT_HEIGHT = 0.004  # object material the pads must cover vertically
HINT_POINT_SPACING = 0.004  # surface sampling of the hulls for grasp analysis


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


def max_hint_opening() -> float:
    """The widest object a grasp hint may close on: the jaws' opening less the script's
    margin (it opens the jaws that much wider than the grasp asks)."""
    return gripper_geometry().max_opening - OPENING_MARGIN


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


def evaluate_grasps(points: np.ndarray, centre_xy, yaws) -> list[GraspHint | None]:
    """Vertical grasps through ``centre_xy`` with closing directions ``yaws``.

    For each yaw: the surface the jaws see is the highest point between the
    open pads; the pads go :data:`~grasp_env.gripper.GRASP_DEPTH` below it (not
    under the gripper's ``pad_floor``). Everything the pads sweep on the way down or
    enclose must fit in :func:`max_hint_opening` and the pads must cover at least
    :data:`MIN_CONTACT_HEIGHT` of material; else that yaw gives ``None``. The
    grasp is re-centred between the outermost contacts.
    """
    gripper = gripper_geometry()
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
        & (opening < max_hint_opening())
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


def derive_grasps(hulls, *, stations: int = 5, yaw_step_deg: float = 10.0) -> tuple[GraspHint, ...]:
    """Grasps from the geometry: the narrowest fitting closing direction at a few stations.

    Stations lie on the footprint's long (principal) axis through its centroid,
    at evenly spaced fractions of its length (centre first); those outside the
    footprint are skipped. At each station the yaw with the smallest opening
    that fits the jaws is kept. May return ``()`` when nothing fits (e.g. the
    YCB pitcher, 14.5 cm wide everywhere).
    """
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
    hints = []
    for offset in offsets:
        centre = centroid + offset * long_axis
        if not shape.buffer(1e-4).contains(shapely.Point(centre)):
            continue
        candidates = [h for h in evaluate_grasps(points, centre, yaws) if h is not None]
        if candidates:
            hints.append(min(candidates, key=lambda h: h.opening))
    return tuple(hints)


def grasps_at(hulls, spots) -> tuple[GraspHint, ...]:
    """Hand-picked ``(x, y, yaw)`` grasp spots, with heights and openings from the geometry."""
    points = surface_points(hulls)
    hints = []
    for x, y, yaw in spots:
        (hint,) = evaluate_grasps(points, (x, y), [yaw])
        if hint is None:
            raise RuntimeError(f"hand-designed grasp at ({x}, {y}, {yaw}) does not fit")
        hints.append(hint)
    return tuple(hints)
