"""Building the MuJoCo scene and naming its parts.

:func:`build_scene` composes ``scene.xml`` (the table, the cameras, the floor and the
light), a robot's MJCF (one of :mod:`grasp_env.robots`, given; attached under the prefix
``"<robot>/"``) and N objects, each added as a free body by :func:`add_object`, and
compiles the whole once. :class:`Scene` gives small named accessors so no other module
does raw index arithmetic on ``MjModel``.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from grasp_env.geometry.camera import PinholeCamera
from grasp_env.objects import ObjectModel
from grasp_env.objects.meshes import MAX_EXTENT, hull_mesh, mass_properties
from grasp_env.paths import asset_path
from grasp_env.sensors.kinect import KINECT_V1

if TYPE_CHECKING:
    from grasp_env.robots.base import Robot

COLLISION_FRICTION = (0.8, 0.01, 0.0001)
VISUAL_GROUP = 2  # Menagerie's convention: visual geoms in group 2, collision geoms in 3
COLLISION_GROUP = 3
# Taken-out objects float in a row here (see Scene.park); the pile box waits at BOX_AWAY.
PARKING_ORIGIN = (3.0, -3.0, 2.0)
PARKING_PITCH = 2.5 * MAX_EXTENT  # wider than any object the loader accepts
BOX_AWAY = (3.0, 3.0, 2.0)
BOX_WALL_THICKNESS = 0.01


@dataclass(frozen=True)
class SceneObject:
    """One object's body in a compiled scene."""

    name: str
    """The catalogue name (or mesh path) it was loaded from."""
    body: int
    qpos: slice
    """Its free joint's 7 position coordinates in ``data.qpos``."""
    qvel: slice
    """Its free joint's 6 velocity coordinates in ``data.qvel``."""
    geoms: frozenset
    """Its collision geoms."""


@dataclass(frozen=True)
class Scene:
    """A compiled scene with the ids the env needs."""

    model: mujoco.MjModel
    table_z: float
    objects: tuple[SceneObject, ...]
    pad_geoms: tuple[int, int]
    actuators: dict
    """The robot's actuator ids by their names in its MJCF."""
    kinect_camera: int
    overview_camera: int
    home_key: int
    tcp_site: int
    box_mocap: int | None = None
    """The mocap index of the pile box's walls (:func:`build_scene` with ``box=``), or None."""
    robot: str = ""
    """The name of the robot the scene was built with."""

    # -- taking objects out of the scene and the pile box in and out --------------------------
    def park(self, data: mujoco.MjData, index: int) -> None:
        """Take object ``index`` out of the scene: it floats at rest at its own spot far from
        the table, cameras and every other parked object (an applied force cancels its
        weight, so it needs no change to the model and it lives in the simulation state)."""
        obj = self.objects[index]
        data.qpos[obj.qpos] = [*parking_spot(index), 1.0, 0.0, 0.0, 0.0]
        data.qvel[obj.qvel] = 0.0
        weight = self.model.body_subtreemass[obj.body] * -self.model.opt.gravity
        data.xfrc_applied[obj.body] = [*weight, 0.0, 0.0, 0.0]

    def is_parked(self, data: mujoco.MjData, index: int) -> bool:
        """Whether object ``index`` is out of the scene (see :meth:`park`)."""
        return bool(np.any(data.xfrc_applied[self.objects[index].body]))

    def place_box(self, data: mujoco.MjData, centre_xy, present: bool) -> None:
        """Stand the pile box's walls on the table around ``centre_xy``, or lift them away."""
        if self.box_mocap is None:
            raise RuntimeError("this scene was built without a pile box")
        where = (*centre_xy, self.table_z) if present else BOX_AWAY
        data.mocap_pos[self.box_mocap] = where

    def object_position(self, data: mujoco.MjData, index: int = 0) -> np.ndarray:
        return data.xpos[self.objects[index].body].copy()

    def object_rotation(self, data: mujoco.MjData, index: int = 0) -> np.ndarray:
        return data.xmat[self.objects[index].body].reshape(3, 3).copy()

    def tcp_position(self, data: mujoco.MjData) -> np.ndarray:
        return data.site_xpos[self.tcp_site].copy()

    def contacts_between(self, data: mujoco.MjData, geoms_a, geoms_b) -> bool:
        """Whether any active contact touches one geom of ``geoms_a`` and one of ``geoms_b``."""
        n = data.ncon
        if n == 0:
            return False
        g1 = data.contact.geom1[:n]
        g2 = data.contact.geom2[:n]
        a = np.isin(g1, list(geoms_a)) & np.isin(g2, list(geoms_b))
        b = np.isin(g2, list(geoms_a)) & np.isin(g1, list(geoms_b))
        return bool(np.any(a | b))

    def pads_touching(self, data: mujoco.MjData, index: int = 0) -> tuple[bool, bool]:
        """Whether the left and the right pad touch object ``index``."""
        geoms = self.objects[index].geoms
        return tuple(self.contacts_between(data, (pad,), geoms) for pad in self.pad_geoms)


def build_scene(
    objects: Sequence[ObjectModel],
    camera: PinholeCamera = KINECT_V1,
    box: tuple[float, float, float] | None = None,
    *,
    robot: Robot,
) -> Scene:
    """Compile ``scene.xml`` with ``robot`` (a :class:`grasp_env.robots.base.Robot`, passed
    down: the scene imports no robot) and each of ``objects`` added as a free body.

    The ``kinect`` camera renders ``camera`` (its field of view and the offscreen buffer
    are set from it, so the rendered image is the one its intrinsics describe). The bodies
    are named ``object_0``, ``object_1``, ... in the order given. ``box`` (inner half
    sizes x, y and the wall height, metres) adds the walls of a box that objects can be
    dropped into (VGN's pile), on a mocap body that :meth:`Scene.place_box` moves in and
    out; it starts lifted away. The robot's home pose is the ``home`` keyframe.
    """
    if not objects:
        raise ValueError("a scene needs at least one object")
    spec = mujoco.MjSpec.from_file(str(asset_path("scene.xml")))
    spec.camera("kinect").fovy = camera.fovy_degrees
    spec.visual.global_.offwidth = camera.width
    spec.visual.global_.offheight = camera.height
    actuators = _add_robot(spec, robot)
    for i, obj in enumerate(objects):
        add_object(spec, obj, body_name=f"object_{i}")
    if box is not None:
        _add_box(spec, box)
    model = spec.compile()
    return _name_parts(model, [obj.name for obj in objects], robot, actuators)


def _add_robot(spec: mujoco.MjSpec, robot: Robot) -> tuple[str, ...]:
    """Attach ``robot``'s MJCF to the world (its parts named ``"<name>/<part>"``) and add its
    home keyframe; returns its actuators' names in its MJCF. Its joints are the scene's
    first (the world has none and the objects come after), so the keyframe lists them."""
    child = mujoco.MjSpec.from_file(str(robot.mjcf))
    child.compiler.degree = False  # included or attached, angles are radians (scene.xml's)
    joints = [joint.name for joint in child.joints]
    actuators = tuple(actuator.name for actuator in child.actuators)
    qpos, ctrl = robot.home()
    for what, values, names in (("joint", qpos, joints), ("actuator", ctrl, actuators)):
        if set(values) != set(names):
            raise ValueError(f"robot {robot.name!r}: home() must give every {what} of "
                             f"{robot.mjcf.name} ({sorted(names)}), got {sorted(values)}")
    if any(joint.type in (mujoco.mjtJoint.mjJNT_FREE, mujoco.mjtJoint.mjJNT_BALL)
           for joint in child.joints):
        raise ValueError(f"robot {robot.name!r}: only hinge and slide joints are supported")
    spec.attach(child, prefix=robot.part(""), frame=spec.worldbody.add_frame())
    spec.add_key(name="home", qpos=[qpos[name] for name in joints],
                 ctrl=[ctrl[name] for name in actuators])
    return actuators


def parking_spot(index: int) -> tuple[float, float, float]:
    """Where :meth:`Scene.park` keeps object ``index``: a row 2 m above the floor, beside
    the room the cameras see, :data:`PARKING_PITCH` apart (so two never touch)."""
    return (PARKING_ORIGIN[0] + PARKING_PITCH * index, *PARKING_ORIGIN[1:])


def _add_box(spec: mujoco.MjSpec, box: tuple[float, float, float]) -> None:
    half_x, half_y, height = (float(v) for v in box)
    body = spec.worldbody.add_body(name="pile_box", mocap=True, pos=BOX_AWAY)
    t = BOX_WALL_THICKNESS / 2
    walls = {  # centre (x, y) and half sizes (x, y) of the four walls
        "pile_box_east": ((half_x + t, 0.0), (t, half_y + 2 * t)),
        "pile_box_west": ((-half_x - t, 0.0), (t, half_y + 2 * t)),
        "pile_box_north": ((0.0, half_y + t), (half_x, t)),
        "pile_box_south": ((0.0, -half_y - t), (half_x, t)),
    }
    for name, ((x, y), (sx, sy)) in walls.items():
        body.add_geom(
            name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=[x, y, height / 2],
            size=[sx, sy, height / 2], friction=COLLISION_FRICTION, condim=3,
            rgba=(0.5, 0.5, 0.55, 1.0),
        )


def add_object(
    spec: mujoco.MjSpec, model: ObjectModel, body_name: str
) -> mujoco.MjsBody:
    """Add ``model`` to ``spec.worldbody`` as a free body named ``body_name``.

    Visual meshes become geoms in group 2 that do not collide and weigh nothing;
    hulls become collision geoms in group 3 (condim 4, friction 0.8), each
    weighing its share of the volume. The body's mass, centre of mass and
    inertia are set explicitly from the hull union, since MuJoCo's inertia of
    scanned shells is wrong. Meshes are named ``<body_name>_visual_<i>`` and
    ``<body_name>_hull_<i>``. Each visual geom has its own material
    ``<body_name>_visual_<i>`` (colour, highlights) and, if textured, a texture of that
    name, laid on by the mesh's texture coordinates.
    """
    visuals, pieces, hull_masses, com, inertia = _spec_geometry(model)
    body = spec.worldbody.add_body(name=body_name)
    body.add_freejoint(name=f"{body_name}_freejoint")
    body.explicitinertial = True
    body.mass = model.mass
    body.ipos = com
    body.fullinertia = [
        inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]
    ]  # fmt: skip
    for i, (visual, geometry) in enumerate(zip(model.visual, visuals, strict=True)):
        name = f"{body_name}_visual_{i}"
        mesh = spec.add_mesh(name=name, **geometry["mesh"])
        # Shell inertia only fixes the mesh frame; it copes with open or overlapping meshes.
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        _add_material(spec, name, visual.material, geometry["texture"])
        body.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=mesh.name,
            material=name,
            contype=0,
            conaffinity=0,
            group=VISUAL_GROUP,
            density=0.0,
        )
    for i, ((vertices, faces), hull_mass) in enumerate(zip(pieces, hull_masses, strict=True)):
        mesh = spec.add_mesh(name=f"{body_name}_hull_{i}", uservert=vertices, userface=faces)
        body.add_geom(
            name=f"{body_name}_hull_{i}",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=mesh.name,
            group=COLLISION_GROUP,
            condim=4,
            friction=COLLISION_FRICTION,
            mass=float(hull_mass),
            rgba=(*model.rgba[:3], 0.5),
        )
    return body


def _add_material(spec: mujoco.MjSpec, name: str, material, texture: bytes | None) -> None:
    """A material ``name`` (and its texture, from the image bytes ``texture``) in ``spec``."""
    added = spec.add_material(
        name=name,
        rgba=material.rgba,
        specular=material.specular,
        shininess=material.shininess,
        emission=material.emission,
    )
    if texture is not None:
        height, width = material.texture.shape[:2]
        added_texture = spec.add_texture(
            name=name, type=mujoco.mjtTexture.mjTEXTURE_2D, width=width, height=height,
            nchannel=3,
        )  # fmt: skip
        added_texture.data = texture
        added.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = name


@functools.lru_cache(maxsize=64)
def _spec_geometry(model: ObjectModel):
    """Flat mesh and texture data for MjSpec and the mass properties, once per model."""
    visuals = []
    for visual in model.visual:
        mesh = {
            "uservert": visual.vertices.ravel().tolist(),
            "userface": visual.faces.ravel().tolist(),
        }
        if visual.texcoords is not None:
            mesh["usertexcoord"] = visual.texcoords.ravel().tolist()
            mesh["userfacetexcoord"] = visual.face_texcoords.ravel().tolist()
        texture = visual.material.texture
        # MuJoCo's texture rows run from v = 0 up; an image's row 0 is its top (v = 1).
        data = None if texture is None else np.ascontiguousarray(texture[::-1]).tobytes()
        visuals.append({"mesh": mesh, "texture": data})
    pieces = []
    for hull in model.hulls:
        piece = hull_mesh(hull)
        pieces.append((piece.vertices.ravel().tolist(), piece.faces.ravel().tolist()))
    hull_masses, com, inertia = mass_properties(model.hulls, model.mass)
    return visuals, pieces, hull_masses, com, inertia


def _id(model, kind, name: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    if i < 0:
        raise RuntimeError(f"scene.xml has no {kind.name} named {name!r}")
    return i


def _scene_object(model: mujoco.MjModel, index: int, name: str) -> SceneObject:
    body = _id(model, mujoco.mjtObj.mjOBJ_BODY, f"object_{index}")
    joint = model.body_jntadr[body]
    qadr, dadr = model.jnt_qposadr[joint], model.jnt_dofadr[joint]
    geoms = frozenset(
        int(g) for g in np.flatnonzero(model.geom_bodyid == body) if model.geom_contype[g]
    )
    return SceneObject(name, int(body), slice(qadr, qadr + 7), slice(dadr, dadr + 6), geoms)


def _name_parts(model: mujoco.MjModel, names: Sequence[str], robot: Robot,
                actuators: Sequence[str]) -> Scene:
    obj_types = mujoco.mjtObj
    part = robot.part
    table = _id(model, obj_types.mjOBJ_GEOM, "table_top")
    table_z = float(model.body_pos[model.geom_bodyid[table]][2] + model.geom_size[table][2])
    return Scene(
        model=model,
        table_z=table_z,
        objects=tuple(_scene_object(model, i, name) for i, name in enumerate(names)),
        pad_geoms=tuple(_id(model, obj_types.mjOBJ_GEOM, part(pad)) for pad in robot.pad_geoms),
        actuators={a: _id(model, obj_types.mjOBJ_ACTUATOR, part(a)) for a in actuators},
        kinect_camera=_id(model, obj_types.mjOBJ_CAMERA, "kinect"),
        overview_camera=_id(model, obj_types.mjOBJ_CAMERA, "overview"),
        home_key=_id(model, obj_types.mjOBJ_KEY, "home"),
        tcp_site=_id(model, obj_types.mjOBJ_SITE, part(robot.tcp_site)),
        box_mocap=_box_mocap(model),
        robot=robot.name,
    )


def _box_mocap(model: mujoco.MjModel) -> int | None:
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "pile_box")
    return None if body < 0 else int(model.body_mocapid[body])
