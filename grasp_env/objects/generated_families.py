"""The shape families of generated objects: one builder each, from convex primitives.

A builder takes a random generator and the graspable width (a fraction of the jaws'
opening, given by :func:`grasp_env.objects.generated.generate`) and returns convex pieces
(point sets, metres; they need not rest or be centred) and the part each belongs to
(``"main"`` or ``"second"``, for its colour). Every concave shape is a union of convex
pieces, so its exact convex decomposition comes with it (no CoACD run).

:data:`FAMILIES` are the ten of protocol v1's test range (``gen:<seed>``), in the order its
family draw indexes them: never reorder or extend it (every ``gen:`` object would change).
:data:`TRAIN_ONLY_FAMILIES` are drawn by the train range (``gen-train:<seed>``) besides them:
thin-walled cups, pans with a long handle, plates with lugs, trays with a rim, objects with
overhangs, long tools lying at an angle, and rigid clusters of small parts.
"""

from __future__ import annotations

import numpy as np
import trimesh

from grasp_env.objects.paper import box, frustum_x, frustum_z

MIN_EXTENT = 0.02  # m, the bounding box's smallest side at least ...
MAX_EXTENT = 0.25  # ... and its largest at most this

# -- builders: (rng, graspable width) -> (convex pieces, the part of each) -----------------
# Sizes in metres; pieces need not rest or be centred (rest_and_centre does that).


def _box(rng, grip):
    width = rng.uniform(MIN_EXTENT, grip)
    length = rng.uniform(width, 0.22)
    height = rng.uniform(MIN_EXTENT, min(0.12, 2.5 * width))
    return [box([0, 0, 0], [length, width, height])], ["main"]


def _cylinder(rng, grip):
    if rng.random() < 0.5:  # standing
        diameter = rng.uniform(0.025, grip)
        height = rng.uniform(0.03, min(0.15, 3.0 * diameter))
        return [frustum_z(0.0, height, diameter / 2, diameter / 2, sections=32)], ["main"]
    # Lying: a many-sided prism on one face (it would roll away as a true cylinder).
    diameter = rng.uniform(MIN_EXTENT, 0.06)
    length = rng.uniform(0.06, 0.22)
    sections = int(rng.choice([6, 8, 12, 16]))
    return [frustum_x(0.0, length, diameter / 2, diameter / 2, sections)], ["main"]


def _tool(rng, grip):
    del grip  # a handle is always narrow
    handle_d = rng.uniform(MIN_EXTENT, 0.035)
    handle_len = rng.uniform(0.07, 0.12)
    sections = int(rng.choice([8, 12]))
    pieces = [frustum_x(0.0, handle_len, handle_d / 2, handle_d / 2, sections)]
    head_len = rng.uniform(0.05, min(0.13, 0.24 - handle_len))
    bottom = -handle_d / 2 * np.cos(np.pi / sections)  # the handle's flat bottom face
    if rng.random() < 0.5:  # a flat blade on the table (spatula, knife)
        thickness = rng.uniform(0.003, 0.008)
        width = rng.uniform(0.01, 0.05)
        pieces.append(box([handle_len - 0.01, -width / 2, bottom],
                          [handle_len + head_len, width / 2, bottom + thickness]))
    else:  # a round shaft on the handle's axis (screwdriver, file)
        shaft = rng.uniform(0.005, 0.012) / 2
        pieces.append(frustum_x(handle_len - 0.01, handle_len + head_len, shaft, shaft, 8))
    return pieces, ["second", "main"]


def _flat_bar(x0, x1, y0, y1, thickness):
    return box([x0, y0, 0.0], [x1, y1, thickness])


def _l_part(rng, grip):
    width = rng.uniform(0.015, min(0.045, grip))
    thickness = rng.uniform(MIN_EXTENT, 0.04)
    a, b = rng.uniform(0.06, 0.2), rng.uniform(0.05, 0.15)
    return [_flat_bar(0, a, 0, width, thickness), _flat_bar(0, width, 0, b, thickness)], [
        "main", "main"]


def _t_part(rng, grip):
    width = rng.uniform(0.015, min(0.045, grip))
    thickness = rng.uniform(MIN_EXTENT, 0.04)
    bar, stem = rng.uniform(0.07, 0.2), rng.uniform(0.05, 0.15)
    return [_flat_bar(-bar / 2, bar / 2, 0, width, thickness),
            _flat_bar(-width / 2, width / 2, width, width + stem, thickness)], ["main", "main"]


def _wall(r_in, r_out, z0, z1, sections, flare=0.0):
    """The ring's wall as ``sections`` convex segments (a flare widens it towards the top)."""
    pieces = []
    for i in range(sections):
        angles = 2 * np.pi * np.array([i, i + 1]) / sections
        points = [[r * np.cos(a), r * np.sin(a), z] for a in angles
                  for r, z in ((r_in, z0), (r_out, z0), (r_in + flare, z1), (r_out + flare, z1))]
        pieces.append(np.array(points))
    return pieces


def _bowl(rng, grip):
    del grip  # held by its wall, whatever its diameter
    radius = rng.uniform(0.04, 0.08)
    height = rng.uniform(0.042, 0.07)  # the pads reach into a shallower one's flaring wall
    wall = rng.uniform(0.004, 0.007)
    # The wall flares out by at most 0.4 of its height (22 deg): the pad inside must clear
    # it on the way down.
    base_r = max(radius * rng.uniform(0.55, 0.8), radius - wall - 0.4 * height)
    base_t = rng.uniform(0.004, 0.007)
    sections = int(rng.choice([16, 20, 24]))
    pieces = [frustum_z(0.0, base_t, base_r, base_r + wall, sections)]
    pieces += _wall(base_r, base_r + wall, 0.0, height, sections, flare=radius - wall - base_r)
    return pieces, ["main"] * len(pieces)


def _rim(rng, grip):
    del grip
    radius = rng.uniform(0.025, 0.07)
    wall = rng.uniform(0.006, min(0.02, radius / 2))
    height = rng.uniform(MIN_EXTENT, 0.05)
    pieces = _wall(radius - wall, radius, 0.0, height, int(rng.choice([16, 20, 24])))
    return pieces, ["main"] * len(pieces)


def _mug(rng, grip):
    radius = rng.uniform(0.028, max(0.03, min(0.045, grip / 2)))
    height = rng.uniform(0.06, 0.11)
    wall = rng.uniform(0.004, 0.006)
    sections = 20
    pieces = [frustum_z(0.0, 0.006, radius, radius, sections)]
    pieces += _wall(radius - wall, radius, 0.0, height, sections)
    reach = rng.uniform(0.02, 0.035)  # how far the handle stands out
    bar = rng.uniform(0.007, 0.012)  # its thickness
    across = rng.uniform(0.01, 0.016) / 2
    low, high = height * rng.uniform(0.15, 0.3), height * rng.uniform(0.7, 0.85)
    x0 = radius - wall  # into the wall, so the handle joins it
    pieces += [
        box([x0, -across, low], [radius + reach, across, low + bar]),
        box([x0, -across, high - bar], [radius + reach, across, high]),
        box([radius + reach - bar, -across, low], [radius + reach, across, high]),
    ]
    return pieces, ["main"] * (len(pieces) - 3) + ["second"] * 3


def _ellipsoid(rng, grip):
    a = rng.uniform(0.015, 0.06)
    b = rng.uniform(0.015, min(a, grip / 2))
    c = rng.uniform(0.013, 0.04)
    points = trimesh.creation.icosphere(subdivisions=2).vertices * [a, b, c]
    cut = -c * rng.uniform(0.6, 0.8)  # a flat base so it does not roll
    points = points[points[:, 2] >= cut]
    rim = np.column_stack([
        a * np.sqrt(1 - (cut / c) ** 2) * np.cos(np.linspace(0, 2 * np.pi, 24, endpoint=False)),
        b * np.sqrt(1 - (cut / c) ** 2) * np.sin(np.linspace(0, 2 * np.pi, 24, endpoint=False)),
        np.full(24, cut),
    ])
    return [np.vstack([points, rim])], ["main"]


def _wedge(rng, grip):
    length = rng.uniform(0.05, 0.15)
    width = rng.uniform(MIN_EXTENT, grip)
    high = rng.uniform(MIN_EXTENT, 0.06)
    low = high * rng.uniform(0.0, 0.4)  # the thin end's height (0: a sharp edge)
    profile = [[0, 0], [length, 0], [length, low], [0, high]]  # in x, z
    points = [[x, y, z] for x, z in profile for y in (-width / 2, width / 2)]
    return [np.unique(np.array(points, dtype=np.float64), axis=0)], ["main"]


# -- the train range's families (never drawn by gen:) --------------------------------------


def _rod(p0, p1, radius, sections=8):
    """A prism of ``sections`` sides and ``radius`` between the points ``p0`` and ``p1``."""
    p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    side = np.cross(axis, [0.0, 0.0, 1.0])
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else np.array([0, 1.0, 0])
    up = np.cross(side, axis)
    angles = -np.pi / 2 + np.pi / sections + 2 * np.pi * np.arange(sections) / sections
    ring = radius * (np.outer(np.cos(angles), side) + np.outer(np.sin(angles), up))
    return np.vstack([p0 + ring, p1 + ring])


def _loop_handle(rng, r_low, r_high, low, high):
    """A mug's C handle on a wall whose outer radius is ``r_low`` at ``low`` and ``r_high``
    at ``high``: two arms into the wall and an upright bar (three boxes)."""
    reach = rng.uniform(0.02, 0.035)
    bar = rng.uniform(0.007, 0.012)
    across = rng.uniform(0.01, 0.016) / 2
    outer = max(r_low, r_high) + reach
    wall_in = 0.004  # into the wall, so the handle joins it
    return [box([r_low - wall_in, -across, low], [outer, across, low + bar]),
            box([r_high - wall_in, -across, high - bar], [outer, across, high]),
            box([outer - bar, -across, low], [outer, across, high])]


def _cup(rng, grip):
    """A thin-walled cup (2.5-4 mm), flaring towards the top, half of them with a handle.

    Its top is wider than ``grip``, so the jaws hold it by the wall: across a narrower
    one's top the grasp script's depth reading falls inside it, and the palm meets the rim.
    """
    height = rng.uniform(0.06, 0.12)
    flare = rng.uniform(0.0, min(0.02, 0.3 * height))  # at most 17 deg: the pads get in
    base_r = rng.uniform(max(0.025, grip / 2 + 0.004 - flare), 0.045)
    wall = rng.uniform(0.0025, 0.004)
    sections = int(rng.choice([20, 24]))
    pieces = [frustum_z(0.0, 0.004, base_r, base_r, sections)]
    pieces += _wall(base_r - wall, base_r, 0.0, height, sections, flare=flare)
    parts = ["main"] * len(pieces)
    if rng.random() < 0.5:
        low, high = height * rng.uniform(0.15, 0.3), height * rng.uniform(0.7, 0.85)
        pieces += _loop_handle(rng, base_r + flare * low / height,
                               base_r + flare * high / height, low, high)
        parts += ["second"] * 3
    return pieces, parts


def _pan(rng, grip):
    """A thin-walled pot with a long straight handle standing out (a saucepan): the handle
    is the part the jaws close on."""
    del grip
    radius = rng.uniform(0.04, 0.07)
    height = rng.uniform(0.045, 0.075)
    wall = rng.uniform(0.003, 0.005)
    sections = int(rng.choice([20, 24]))
    pieces = [frustum_z(0.0, 0.005, radius, radius, sections)]
    pieces += _wall(radius - wall, radius, 0.0, height, sections)
    length = rng.uniform(0.07, min(0.12, MAX_EXTENT - 2 * radius - 0.005))
    thick = rng.uniform(0.012, 0.02)  # upright
    half = rng.uniform(0.015, 0.025) / 2  # across
    top = height - rng.uniform(0.0, 0.012)
    rise = rng.uniform(0.0, 0.025)  # the far end higher: a handle angled up
    x0, x1 = radius - wall, radius + length
    pieces.append(np.array([[x, y, z] for x, dz in ((x0, 0.0), (x1, rise))
                            for y in (-half, half) for z in (top - thick + dz, top + dz)]))
    return pieces, ["main"] * (len(pieces) - 1) + ["second"]


def _plate(rng, grip):
    """A flat round plate with a low rim and two lugs standing out, held by a lug (the
    rim of a plate is too low for a pad to reach inside it)."""
    del grip
    lug_reach = rng.uniform(0.035, 0.045)
    radius = rng.uniform(0.06, min(0.09, MAX_EXTENT / 2 - lug_reach - 0.002))
    floor = rng.uniform(0.004, 0.007)
    rim = rng.uniform(0.008, 0.015)  # the rim's height above the floor
    wall = rng.uniform(0.004, 0.008)
    sections = int(rng.choice([24, 32]))
    base_r = radius - rng.uniform(0.0, 0.01)  # the rim flares out a little
    pieces = [frustum_z(0.0, floor, base_r, base_r, sections)]
    pieces += _wall(base_r - wall, base_r, 0.0, floor + rim, sections, flare=radius - base_r)
    lug_height = max(MIN_EXTENT, floor + rim) + rng.uniform(0.0, 0.008)
    lug_half = rng.uniform(0.025, 0.045) / 2
    for sign in (1.0, -1.0):
        inner, outer = sign * (base_r - wall), sign * (radius + lug_reach)
        pieces.append(box([min(inner, outer), -lug_half, 0.0],
                          [max(inner, outer), lug_half, lug_height]))
    return pieces, ["main"] * (len(pieces) - 2) + ["second"] * 2


def _tray(rng, grip):
    """A rectangular tray with a rim tall enough for a pad inside it, held by a side wall;
    a narrow one across its whole width."""
    width = rng.uniform(0.05, 0.16)
    length = rng.uniform(max(width, 0.1), 0.22)
    height = rng.uniform(0.045, 0.06) if width > grip else rng.uniform(MIN_EXTENT, 0.05)
    floor = rng.uniform(0.004, 0.006)
    wall = rng.uniform(0.004, 0.008)
    x, y = length / 2, width / 2
    pieces = [box([-x, -y, 0.0], [x, y, floor]),
              box([-x, -y, 0.0], [x, -y + wall, height]), box([-x, y - wall, 0.0], [x, y, height]),
              box([-x, -y, 0.0], [-x + wall, y, height]), box([x - wall, -y, 0.0], [x, y, height])]
    return pieces, ["main"] * len(pieces)


def _overhang(rng, grip):
    """A part held above the table by a narrower one: a cap on a post (a mushroom, a lidded
    box), a slab on two legs (a bridge) or an arm standing out from a post on a foot."""
    kind = rng.integers(3)
    if kind == 0:  # a cap on a post: the jaws close across the cap
        cap = rng.uniform(0.035, grip)
        post = rng.uniform(MIN_EXTENT, cap - 0.012)
        stand = rng.uniform(0.03, 0.08)
        cap_t = rng.uniform(0.01, 0.02)
        if rng.random() < 0.5:
            sections = int(rng.choice([12, 16, 20]))
            return [frustum_z(0.0, stand, post / 2, post / 2, sections),
                    frustum_z(stand, stand + cap_t, cap / 2, cap / 2, sections)], ["main", "second"]
        return [box([-post / 2, -post / 2, 0.0], [post / 2, post / 2, stand]),
                box([-cap / 2, -cap / 2, stand], [cap / 2, cap / 2, stand + cap_t])], [
            "main", "second"]
    if kind == 1:  # a slab on two legs
        span = rng.uniform(0.1, 0.22)
        across = rng.uniform(MIN_EXTENT, grip)
        leg = rng.uniform(0.015, 0.03)
        clear = rng.uniform(0.015, 0.05)
        slab = rng.uniform(0.008, 0.02)
        legs = [box([x0, -across / 2, 0.0], [x0 + leg, across / 2, clear])
                for x0 in (-span / 2, span / 2 - leg)]
        return [*legs, box([-span / 2, -across / 2, clear], [span / 2, across / 2,
                                                             clear + slab])], [
            "second", "second", "main"]
    # An arm standing out from a post on a foot (a bracket, a lamp): the foot keeps it up.
    foot = rng.uniform(0.06, 0.1)
    post = rng.uniform(MIN_EXTENT, 0.035)
    high = rng.uniform(0.05, 0.1)
    arm = rng.uniform(0.05, min(0.12, MAX_EXTENT - foot))
    arm_w, arm_t = rng.uniform(MIN_EXTENT, 0.035), rng.uniform(0.012, 0.02)
    foot_t = rng.uniform(0.008, 0.015)
    return [box([-foot / 2, -foot / 2, 0.0], [foot / 2, foot / 2, foot_t]),
            box([-post / 2, -post / 2, 0.0], [post / 2, post / 2, high]),
            box([-post / 2, -arm_w / 2, high - arm_t], [post / 2 + arm, arm_w / 2, high])], [
        "second", "main", "main"]


def _long_tool(rng, grip):
    """A long thin handle (12-20 cm) at an angle: propped up by a head at one end (a
    hammer, a mallet), or bent in the table's plane (a cranked tool)."""
    del grip
    radius = rng.uniform(0.006, 0.012)
    sections = int(rng.choice([8, 12]))
    length = rng.uniform(0.12, 0.2)
    if rng.random() < 0.5:  # a head block lifts one end: the handle slants up to it
        head_x, head_y = rng.uniform(0.02, 0.03), rng.uniform(0.05, 0.08)
        head_z = rng.uniform(0.03, 0.045)
        attach = rng.uniform(0.5, 0.8) * head_z  # where the handle meets the head
        head = box([length, -head_y / 2, 0.0], [length + head_x, head_y / 2, head_z])
        handle = _rod([0.0, 0.0, radius], [length + head_x / 2, 0.0, attach], radius, sections)
        return [handle, head], ["main", "second"]
    bend = np.deg2rad(rng.uniform(20.0, 70.0)) * rng.choice([-1.0, 1.0])
    first = length * rng.uniform(0.4, 0.6)
    knee = np.array([first, 0.0])
    end = knee + (length - first) * np.array([np.cos(bend), np.sin(bend)])
    thin = radius * rng.uniform(0.6, 1.0)
    # Both arms lie flat on the table (their prisms' bottom faces at z = 0): a gap under
    # one leaves no flat face to rest on, and the tool would stand on its end.
    lift, thin_lift = (r * np.cos(np.pi / sections) for r in (radius, thin))
    return [_rod([0.0, 0.0, lift], [*knee, lift], radius, sections),
            _rod([*knee, thin_lift], [*end, thin_lift], thin, sections),
            frustum_z(0.0, 2 * radius, radius, radius, sections) + [*knee, 0.0]], [
        "main", "second", "main"]


def _cluster(rng, grip):
    """Three to six small convex parts (boxes, upright cylinders, lumps) rigidly joined,
    each set against one before it, some stacked on another: one body."""
    del grip
    pieces, parts = [], []
    overlap = 0.004  # each part sunk this far into the one it joins
    for index in range(int(rng.integers(3, 7))):
        size = rng.uniform(MIN_EXTENT, 0.04, size=3)
        shape = rng.integers(3)
        if shape == 0:
            piece = box(-size / 2, size / 2)
        elif shape == 1:
            piece = frustum_z(-size[2] / 2, size[2] / 2, size[0] / 2, size[0] / 2, 12)
        else:
            piece = trimesh.creation.icosphere(subdivisions=1).vertices * size / 2
        if pieces:
            on_table = [p for p in pieces if p[:, 2].min() < 1e-9]  # beside these only
            stacked = rng.random() < 0.25
            choice = pieces if stacked else on_table
            anchor = choice[int(rng.integers(len(choice)))]
            centre = (anchor.min(axis=0) + anchor.max(axis=0)) / 2
            if stacked:  # on top of it, sunk in by the overlap
                offset = np.array([*rng.uniform(-0.005, 0.005, 2),
                                   (np.ptp(anchor[:, 2]) + np.ptp(piece[:, 2])) / 2 - overlap])
            else:  # beside it on the table: the discs inside both footprints overlap
                angle = rng.uniform(0.0, 2 * np.pi)
                apart = (np.ptp(anchor[:, :2], axis=0).min() + np.ptp(piece[:, :2], axis=0).min()
                         ) / 2 - overlap
                offset = np.array([apart * np.cos(angle), apart * np.sin(angle),
                                   np.ptp(piece[:, 2]) / 2 - centre[2]])
            piece = piece + centre + offset
        else:
            piece = piece - [0.0, 0.0, piece[:, 2].min()]
        pieces.append(piece)
        parts.append("main" if index % 2 == 0 else "second")
    return pieces, parts


TEST_BUILDERS = {
    "box": _box,
    "cylinder": _cylinder,
    "tool": _tool,
    "l_part": _l_part,
    "t_part": _t_part,
    "bowl": _bowl,
    "rim": _rim,
    "mug": _mug,
    "ellipsoid": _ellipsoid,
    "wedge": _wedge,
}
TRAIN_ONLY_BUILDERS = {
    "cup": _cup,
    "pan": _pan,
    "plate": _plate,
    "tray": _tray,
    "overhang": _overhang,
    "long_tool": _long_tool,
    "cluster": _cluster,
}
BUILDERS = TEST_BUILDERS | TRAIN_ONLY_BUILDERS
"""Family name -> builder ``(rng, graspable width) -> (convex pieces, their parts)``."""
FAMILIES = tuple(TEST_BUILDERS)
"""The test range's families, in the order its family draw indexes them (fixed)."""
TRAIN_ONLY_FAMILIES = tuple(TRAIN_ONLY_BUILDERS)
"""The families only the train range draws."""
