"""Clear-the-table episodes in clutter: the task of ``PyramidGraspClutter-v0``.

VGN's clutter-removal protocol (Breyer et al., CoRL 2020; ``clutter_removal.py`` of
ethz-asl/vgn): a round starts with ``n_objects`` objects, either a *pile* (dropped one by
one into a box over the table centre, then the box is taken away and they settle) or
*packed* (standing in their resting pose at random yaws, not touching). Every step is one
grasp attempt; a lifted object is taken out, the others stay where the attempt left them.
The round ends when the table is clear (``terminated``) or is cut short (``truncated``)
after ``max_attempts`` attempts or ``max_consecutive_failures`` failures in a row. Objects
that leave the workspace (off the table, out of the camera's view or the robot's reach)
are taken out and counted as fallen. The round's counts live in the task
(:class:`ClutterTask`, a :class:`~grasp_env.tasks.base.Task`).

The scene holds every object an episode may draw (each once, or as often as one episode
could need it), compiled once; objects not in the round float at rest far from the table
(:meth:`grasp_env.scene.Scene.park`), so a reset never recompiles the model or remakes a
renderer.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np
import shapely
from shapely import affinity

from grasp_env.geometry.grasp_pose import pose_to_rectangle
from grasp_env.hand import HandGeometry
from grasp_env.hand_mjcf import reference_hand
from grasp_env.objects import ObjectModel
from grasp_env.objects.grasp_hints import (
    COLLISION_MARGIN,
    SAFE_CLEARANCE,
    PlacedObjects,
    derive_grasps,
    footprint_of,
    hand_grasps,
    reference_opening,
)
from grasp_env.objects.meshes import total_volume
from grasp_env.objects.splits import resolve_objects
from grasp_env.robots.motion import SimulationUnstable, check_duration, warning_summary
from grasp_env.scene import Scene
from grasp_env.tasks.base import (
    AfterAttempt,
    EpisodeRecord,
    Failure,
    Outcome,
    Simulation,
    success_reward,
)

LAYOUTS = ("pile", "packed")
LAYOUT_DRAWS = 20  # object sets drawn before a reset gives up on a layout

# The pile: a box of 26 x 26 cm inside, 12 cm walls, at the table centre (VGN's workspace is
# a 30 cm cube); objects are dropped over its central third, each with its lowest point this
# far above the highest point of what is already in the box.
PILE_BOX = (0.13, 0.13, 0.12)
PILE_DROP_SPREAD = 1 / 3
PILE_DROP_GAP = 0.03
# Packed: objects stand in this box around the table centre, at least PACKED_GAP apart,
# placed biggest footprint first (a long spatula last rarely finds room).
PACKED_HALF = (0.22, 0.17)
PACKED_GAP = 0.01
PACKED_TRIES = 200  # positions tried per object before the whole layout is drawn again
PACKED_RESTARTS = 20
# A packed request is tried at make time on this many draws (a fixed seed), each given this
# many restarts: a request that fits none of them would spend ~20 s failing at reset.
FIT_CHECK_DRAWS, FIT_CHECK_RESTARTS = 4, 5
# A request fits if the smallest objects it could draw fill at most this share of the pile
# box's volume (hull volumes; they heap above the walls too) or of the packed area
# (footprints grown by half the gap).
CAPACITY = {"pile": 0.35, "packed": 0.5}
# An object whose centre of mass leaves this box around the table centre (the Kinect sees
# about 0.98 x 0.73 m, the gantry reaches x in +-0.4 m) or drops below the table top has
# fallen and is taken out.
WORKSPACE_HALF = (0.40, 0.30)
# At rest: every object slower than these; settling runs in SETTLE_CHUNK_S chunks until
# then, for at most DROP_SETTLE_S after each drop and SETTLE_S after the box is gone or an
# attempt is over.
REST_SPEED = 0.005  # m/s
REST_SPIN = 0.1  # rad/s
SETTLE_CHUNK_S = 0.05
DROP_SETTLE_S = 0.6
SETTLE_S = 2.0
MAX_SETTLE_S = 10 * SETTLE_S  # a longer settle is refused: MuJoCo's C loop cannot be stopped
# An object whose up axis is tilted more than this from the vertical no longer rests in the
# pose its catalogue grasps were made for: its reference grasps are derived where it lies.
UPRIGHT_TILT = np.radians(8.0)


class LayoutError(RuntimeError):
    """These objects found no layout (the env then draws others)."""


def object_choices(objects) -> tuple[str, ...]:
    """The names a round draws from: a spec of
    :func:`~grasp_env.objects.splits.resolve_objects` (``"catalogue"``: every built-in
    object, ``"paper"``, ``"ycb"``, ``"train"``, ``"test"``, ``"gen:<seed>"``, names and
    mesh paths, or a list of them)."""
    return tuple(resolve_objects(objects))


class ClutterTask:
    """Clear the table of ``n_objects`` objects (see the module docstring).

    Args:
        layout: ``"pile"`` or ``"packed"``.
        n_objects: Objects at the start of a round.
        objects: What a round draws from (:func:`object_choices`); a round draws distinct
            scene bodies, so an object repeats only where the choices are fewer than
            ``n_objects``.
        max_attempts: Attempts before the round is truncated (default ``n_objects + 2``).
        max_consecutive_failures: Failed attempts in a row that truncate the round.
    """

    def __init__(self, layout: str = "pile", n_objects: int = 5, objects="catalogue",
                 max_attempts: int | None = None, max_consecutive_failures: int = 2):
        if layout not in LAYOUTS:
            raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
        for name, value in (("n_objects", n_objects),
                            ("max_consecutive_failures", max_consecutive_failures),
                            ("max_attempts", max_attempts)):
            if value is None and name == "max_attempts":
                continue
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(f"{name} must be a whole number >= 1, got {value!r}")
        self.layout = layout
        self.n_objects = int(n_objects)
        self.max_attempts = int(n_objects + 2 if max_attempts is None else max_attempts)
        self.max_consecutive_failures = int(max_consecutive_failures)
        self.choices = object_choices(objects)
        self.object_names = self.choices
        copies = math.ceil(self.n_objects / len(self.choices))
        self.bodies = self.choices * copies
        """The scene's bodies, by name: every choice, as often as one round could need it."""
        self._round: dict | None = None

    @property
    def scene_box(self) -> tuple[float, float, float] | None:
        """The pile box the scene needs (:func:`grasp_env.scene.build_scene`), or None."""
        return PILE_BOX if self.layout == "pile" else None

    def check_fits(self, models: Sequence[ObjectModel]) -> None:
        """Raise ValueError if no round of this task fits its layout; ``models`` are those of
        :attr:`bodies`. Checked before any simulation."""
        n = self.n_objects
        if self.layout == "pile":
            sizes = sorted(_hull_volume(model) for model in models)
            room = 4 * PILE_BOX[0] * PILE_BOX[1] * PILE_BOX[2] * CAPACITY["pile"]
            what = "hull volume", "m^3", f"the {2 * PILE_BOX[0]:.2f} x {2 * PILE_BOX[1]:.2f} x " \
                f"{PILE_BOX[2]:.2f} m pile box"
        else:
            for name, model in zip(self.bodies, models, strict=True):
                if not _fits_area(model):
                    raise ValueError(
                        f"object {name!r} does not fit the packed layout's "
                        f"{2 * PACKED_HALF[0]:.2f} x {2 * PACKED_HALF[1]:.2f} m area at any yaw; "
                        "leave it out or use layout='pile'")
            sizes = sorted(_footprint_area(model) for model in models)
            room = 4 * PACKED_HALF[0] * PACKED_HALF[1] * CAPACITY["packed"]
            what = "footprint", "m^2", f"the {2 * PACKED_HALF[0]:.2f} x " \
                f"{2 * PACKED_HALF[1]:.2f} m packed area"
        need = sum(sizes[:n])
        if need > room:
            raise ValueError(
                f"n_objects={n} do not fit a {self.layout} layout: the {n} smallest objects "
                f"one could draw take {need:.3g} {what[1]} of {what[0]}, {what[2]} holds at "
                f"most {room:.3g} ({CAPACITY[self.layout]:.0%}); ask for fewer objects")
        if self.layout == "packed":
            self._check_packs(models)

    def _check_packs(self, models: Sequence[ObjectModel]) -> None:
        """Raise ValueError unless one of a few draws of a round stands apart in the packed
        area (the reset's own placement, on the footprints alone: no simulation)."""
        rng = np.random.default_rng(0)
        footprints = [footprint_of(model.hulls) for model in models]
        for _ in range(FIT_CHECK_DRAWS):
            chosen = rng.choice(len(models), size=self.n_objects, replace=False)
            order = sorted(chosen, key=lambda i: -footprints[i].area)
            if _pack([footprints[i] for i in order], rng, FIT_CHECK_RESTARTS) is not None:
                return
        raise ValueError(
            f"n_objects={self.n_objects} could not be stood apart in the packed layout's "
            f"{2 * PACKED_HALF[0]:.2f} x {2 * PACKED_HALF[1]:.2f} m area in any of "
            f"{FIT_CHECK_DRAWS} draws of {list(self.choices)[:6]}"
            f"{'...' if len(self.choices) > 6 else ''}; ask for fewer objects or use "
            "layout='pile'")

    # -- the round's scene --------------------------------------------------------------------
    def scene_objects(self, rng: np.random.Generator) -> tuple[str, ...]:
        """Every round's scene: all of :attr:`bodies` (compiled once)."""
        del rng
        return self.bodies

    def episode_objects(self, rng: np.random.Generator) -> tuple[int, ...]:
        """The scene bodies of a new round, in the order they are placed."""
        chosen = rng.choice(len(self.bodies), size=self.n_objects, replace=False)
        return tuple(int(i) for i in chosen)

    def initialize_episode(self, sim: Simulation, rng: np.random.Generator) -> dict:
        """Draw the round's objects and lay them out (others where no layout fits, up to
        :data:`LAYOUT_DRAWS` draws); those that fall off while they settle are taken out."""
        scene, data = sim.scene, sim.data
        for _ in range(LAYOUT_DRAWS):
            chosen = self.episode_objects(rng)
            try:
                self.spawn(scene, data, rng, chosen)
                break
            except LayoutError:  # these do not fit together (the packed area): draw others
                continue
            except SimulationUnstable as error:
                names = [scene.objects[i].name for i in chosen]
                raise RuntimeError(f"objects {names} did not settle: {error}") from None
        else:
            raise RuntimeError(f"no {LAYOUT_DRAWS} draws of {self.n_objects} objects fit "
                               f"the {self.layout} layout; ask for fewer or smaller objects")
        on_table = list(chosen)
        fallen = self._take_out_fallen(scene, data, on_table)
        self._round = {"chosen": list(chosen), "on_table": on_table, "fallen": fallen,
                       "at_start": len(on_table), "attempts": 0, "successes": 0, "removed": 0,
                       "failures_in_row": 0}
        return {
            "objects": [scene.objects[i].name for i in chosen],
            "objects_remaining": len(on_table),
            "objects_fallen": fallen,
            "settled": at_rest(scene, data, on_table),
        }

    def spawn(self, scene: Scene, data: mujoco.MjData, rng: np.random.Generator,
              chosen: Sequence[int]) -> int:
        """Lay out the ``chosen`` bodies (the others parked) and let them settle; returns the
        physics steps run. Raises :class:`~grasp_env.robots.motion.SimulationUnstable`."""
        for index in range(len(scene.objects)):
            scene.park(data, index)
        if self.layout == "pile":
            return self._drop_pile(scene, data, rng, chosen)
        return self._place_packed(scene, data, rng, chosen)

    def _drop_pile(self, scene, data, rng, chosen) -> int:  # never fails: the box holds a heap
        scene.place_box(data, (0.0, 0.0), present=True)
        spread = np.array(PILE_BOX[:2]) * PILE_DROP_SPREAD
        local = {i: _vertices(scene, i) for i in chosen}  # each body's hull vertices, once
        steps = 0
        for k, index in enumerate(chosen):
            quat = rng.normal(size=4)  # a uniformly random orientation
            quat /= np.linalg.norm(quat)
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, quat)
            points = local[index] @ rot.reshape(3, 3).T
            centre = rng.uniform(-spread, spread)
            offset = (points[:, :2].min(axis=0) + points[:, :2].max(axis=0)) / 2
            top = max((_world_top(scene, data, i, local[i]) for i in chosen[:k]),
                      default=scene.table_z)
            position = [*(centre - offset), top + PILE_DROP_GAP - points[:, 2].min()]
            _place(scene, data, index, position, quat)
            steps += settle(scene, data, chosen[:k + 1], DROP_SETTLE_S)
        scene.place_box(data, (0.0, 0.0), present=False)
        return steps + settle(scene, data, chosen, SETTLE_S)

    def _place_packed(self, scene, data, rng, chosen) -> int:
        footprints = {i: _footprint(_vertices(scene, i)) for i in chosen}
        order = sorted(chosen, key=lambda i: -footprints[i].area)
        poses = _pack([footprints[i] for i in order], rng)
        if poses is None:
            names = [scene.objects[i].name for i in chosen]
            raise LayoutError(f"could not stand {names} apart in the packed area in "
                              f"{PACKED_RESTARTS} tries")
        for index, (xy, yaw) in zip(order, poses, strict=True):
            quat = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
            _place(scene, data, index, [*xy, scene.table_z + 0.001], quat)
        return settle(scene, data, chosen, SETTLE_S)

    def fallen(self, scene: Scene, data: mujoco.MjData, indices: Sequence[int]) -> list[int]:
        """Those of ``indices`` that have left the workspace."""
        out = []
        for index in indices:
            com = data.xipos[scene.objects[index].body]
            if (np.any(np.abs(com[:2]) > WORKSPACE_HALF) or com[2] < scene.table_z
                    or not np.all(np.isfinite(com))):
                out.append(index)
        return out

    def _take_out_fallen(self, scene: Scene, data: mujoco.MjData, on_table: list[int]) -> int:
        """Park the objects of ``on_table`` that left the workspace; returns how many."""
        fallen = self.fallen(scene, data, on_table)
        for index in fallen:
            scene.park(data, index)
            on_table.remove(index)
        if fallen:
            mujoco.mj_forward(scene.model, data)
        return len(fallen)

    # -- the rules ----------------------------------------------------------------------------
    def attempt_info(self, info: dict, outcome: Outcome | None, sim: Simulation) -> dict:
        """``info`` with ``grasped_object``: the name of the object both pads closed on."""
        del sim
        info = dict(info)
        grasped = None if outcome is None else outcome.grasped_object
        info["grasped_object"] = None if grasped is None else self.bodies[grasped]
        return info

    def after_attempt(self, sim: Simulation, outcome: Outcome | None,
                      info: dict) -> AfterAttempt:
        """A lifted object is taken out (reward 1, else 0); the robot clears the way (open,
        rise, home) and what is left settles, for at most :data:`SETTLE_S`; objects that
        left the workspace are taken out, and the next attempt gets a new frame. A scene that
        blows up goes back to the frame's state (less the object lifted out) and the round
        is cut short (truncated). The round ends (:meth:`_round_end`) and its counts are
        the info (:meth:`_round_info`)."""
        rnd = self._state()
        scene, data = sim.scene, sim.data
        rnd["attempts"] += 1
        steps = 0
        amended = {}
        if outcome is None or outcome.failure == Failure.SIM_UNSTABLE:
            sim.restore()  # nothing moved (or the state broke): go on from the frame's state
        cut_short = False
        try:
            if outcome is not None and outcome.success:
                index = outcome.grasped_object  # a scene body index, as the motion reports
                scene.park(data, index)  # taken out of the hand and the scene
                rnd["on_table"].remove(index)
                rnd["removed"] += 1
            if outcome is not None and outcome.failure != Failure.SIM_UNSTABLE:
                steps += sim.motion.retreat(data)
                steps += settle(scene, data, rnd["on_table"], max_seconds=SETTLE_S)
        except SimulationUnstable as error:
            # The scene after the attempt blew up: the round cannot go on from it. Back to
            # the frame's state, less the object already lifted out (the counts hold it).
            sim.restore()
            if outcome is not None and outcome.success:
                scene.park(data, outcome.grasped_object)
                mujoco.mj_forward(scene.model, data)
            cut_short = True
            amended["failure"] = info["failure"] or Failure.SIM_UNSTABLE
            amended["warning"] = str(error) or warning_summary(data)
        success = bool(info["success"])
        rnd["successes"] += success
        rnd["failures_in_row"] = 0 if success else rnd["failures_in_row"] + 1
        rnd["fallen"] += self._take_out_fallen(scene, data, rnd["on_table"])
        terminated, truncated = self._round_end()
        truncated = bool(truncated or (cut_short and not terminated))
        return AfterAttempt(
            reward=success_reward(outcome), terminated=terminated, truncated=truncated,
            info={**amended, **self._round_info(sim, terminated or truncated)},
            new_frame=True, sim_steps=steps)

    def _round_end(self) -> tuple[bool, bool]:
        """``(terminated, truncated)``: terminated when the table is clear; truncated after
        :attr:`max_attempts` attempts or :attr:`max_consecutive_failures` failures in a row."""
        rnd = self._state()
        if not rnd["on_table"]:
            return True, False
        return False, (rnd["attempts"] >= self.max_attempts
                       or rnd["failures_in_row"] >= self.max_consecutive_failures)

    def _round_info(self, sim: Simulation, over: bool) -> dict:
        """The round's counts; at its end (``over``) also ``grasp_success_rate`` and
        ``declutter_rate``."""
        rnd = self._state()
        info = {
            "objects_remaining": len(rnd["on_table"]),
            "objects_fallen": rnd["fallen"],
            "attempts": rnd["attempts"],
            "settled": at_rest(sim.scene, sim.data, rnd["on_table"]),
        }
        if over:
            info["grasp_success_rate"] = rnd["successes"] / rnd["attempts"]
            info["declutter_rate"] = rnd["removed"] / max(rnd["at_start"], 1)
        return info

    def _state(self) -> dict:
        if self._round is None:
            raise RuntimeError("the clutter task has no round: initialize_episode() first")
        return self._round

    # -- ground truth -------------------------------------------------------------------------
    def reference_rectangles(self, sim: Simulation,
                             record: EpisodeRecord) -> tuple[np.ndarray, np.ndarray]:
        """:func:`reference_rectangles` of the objects still on the table at the frame; the
        owners index the round's objects (``reset``'s ``info["objects"]``)."""
        rnd = self._state()
        on_table = rnd["on_table"]
        depth = record.obs["depth"]
        rects, owners = reference_rectangles(
            [sim.model_of(record.objects[i]) for i in on_table],
            [record.object_poses[i] for i in on_table],
            sim.scene.table_z, record.obs["intrinsics"], record.camera_pose,
            (depth.shape[1], depth.shape[0]), sim.hand)
        episode_index = np.array([rnd["chosen"].index(i) for i in on_table], np.int64)
        return rects, (episode_index[owners] if len(owners) else owners)


def reference_rectangles(
    models: Sequence[ObjectModel],
    poses: Sequence[tuple[np.ndarray, np.ndarray]],
    table_z: float,
    intrinsics: np.ndarray,
    camera_pose: np.ndarray,
    image_size: tuple[int, int],
    hand: HandGeometry | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Image rectangles of grasps known to be good where the objects lie, best first.

    An object resting as in its catalogue frame (tilted by at most
    :data:`UPRIGHT_TILT`) keeps its catalogue grasps; one lying otherwise gets grasps
    derived for the pose it is in (:func:`~grasp_env.objects.grasp_hints.derive_grasps`).
    A grasp is kept if the gripper, descending to where the script's depth rule puts it
    (which reads whatever object lies under the rectangle), clears every neighbour by
    :data:`~grasp_env.objects.grasp_hints.COLLISION_MARGIN`. Best first: grasps
    clearing the neighbours by
    :data:`~grasp_env.objects.grasp_hints.SAFE_CLEARANCE`, the highest object first
    (the top of a pile before what it rests on), each object's grasps in its own order;
    then the tighter ones, most clearance first.

    Returns:
        ``(N, 5)`` float32 rectangles and the ``(N,)`` index (into ``models``) of the
        object of each.
    """
    hand = reference_hand() if hand is None else hand
    width, height = image_size
    placed = [_in_table_frame(model, pos, rot, table_z)
              for model, (pos, rot) in zip(models, poses, strict=True)]
    scene = PlacedObjects(placed, hand)
    ranked = []
    for index, (model, (pos, rot), hulls) in enumerate(zip(models, poses, placed,
                                                            strict=True)):
        top = max(float(h[:, 2].max()) for h in hulls)
        for rank, (xy, yaw, opening) in enumerate(_grasps_where_lying(model, pos, rot,
                                                                      hulls, hand)):
            seen = scene.seen_surface(xy, yaw, opening)
            pad_z = float(hand.grasp_height(seen))
            gap = scene.neighbour_clearance(index, xy, yaw, opening, pad_z)
            if gap < COLLISION_MARGIN:
                continue
            rect = pose_to_rectangle(
                np.array([xy[0], xy[1], seen + table_z]), yaw,
                float(reference_opening(opening, hand)), hand.pad_length, intrinsics,
                camera_pose)
            if 0 <= rect[0] < width and 0 <= rect[1] < height:
                tight = gap < SAFE_CLEARANCE
                key = (tight, -gap if tight else -top, rank)
                ranked.append((key, rect, index))
    ranked.sort(key=lambda entry: entry[0])
    return (np.array([r for _, r, _ in ranked], dtype=np.float32).reshape(-1, 5),
            np.array([i for _, _, i in ranked], dtype=np.int64))


def settle(scene: Scene, data: mujoco.MjData, indices: Sequence[int], max_seconds: float) -> int:
    """Step until the objects ``indices`` are at rest, for at most ``max_seconds``; returns
    the steps run. Raises :class:`~grasp_env.robots.motion.SimulationUnstable`, and ValueError
    for a ``max_seconds`` beyond :data:`MAX_SETTLE_S`."""
    check_duration("max_seconds", max_seconds, MAX_SETTLE_S)
    model = scene.model
    chunk = max(1, round(SETTLE_CHUNK_S / model.opt.timestep))
    limit = max(chunk, round(max_seconds / model.opt.timestep))
    steps = 0
    while steps < limit:
        mujoco.mj_step(model, data, nstep=chunk)
        steps += chunk
        if np.any(data.warning.number) or not np.all(np.isfinite(data.qpos)):
            raise SimulationUnstable(warning_summary(data))
        if at_rest(scene, data, indices):
            break
    return steps


def at_rest(scene: Scene, data: mujoco.MjData, indices: Sequence[int]) -> bool:
    for index in indices:
        v = data.qvel[scene.objects[index].qvel]
        if np.linalg.norm(v[:3]) > REST_SPEED or np.linalg.norm(v[3:]) > REST_SPIN:
            return False
    return True


def _place(scene: Scene, data: mujoco.MjData, index: int, position, quat) -> None:
    obj = scene.objects[index]
    data.qpos[obj.qpos] = [*position, *quat]
    data.qvel[obj.qvel] = 0.0
    data.xfrc_applied[obj.body] = 0.0  # back in the scene: its weight counts again
    mujoco.mj_forward(scene.model, data)


def _vertices(scene: Scene, index: int) -> np.ndarray:
    """Every hull vertex of body ``index``, in its frame."""
    model = scene.model
    points = []
    for geom in sorted(scene.objects[index].geoms):
        mesh = model.geom_dataid[geom]
        start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        local = model.mesh_vert[start:start + count]
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[geom])
        points.append(model.geom_pos[geom] + local @ rot.reshape(3, 3).T)
    return np.concatenate(points)


def _world_top(scene: Scene, data: mujoco.MjData, index: int, local: np.ndarray) -> float:
    """The highest point of body ``index``, whose vertices in its frame are ``local``."""
    body = scene.objects[index].body
    points = data.xpos[body] + local @ data.xmat[body].reshape(3, 3).T
    return float(points[:, 2].max())


def _footprint(vertices: np.ndarray) -> shapely.Geometry:
    """A body's footprint in its frame: the convex hull of its hull vertices seen from above."""
    return shapely.MultiPoint(vertices[:, :2]).convex_hull


def _hull_volume(model: ObjectModel) -> float:
    return total_volume(model.hulls)


def _pack(footprints: Sequence[shapely.Geometry], rng: np.random.Generator,
          restarts: int = PACKED_RESTARTS) -> list | None:
    """``(xy, yaw)`` of each footprint (in this order) inside the packed area, each at least
    :data:`PACKED_GAP` from the others, by random tries (:data:`PACKED_TRIES` per object, the
    whole layout drawn again up to ``restarts`` times); None when none worked."""
    area = shapely.box(-PACKED_HALF[0], -PACKED_HALF[1], PACKED_HALF[0], PACKED_HALF[1])
    for _ in range(restarts):
        placed, poses = [], []
        for footprint in footprints:
            for _ in range(PACKED_TRIES):
                yaw = rng.uniform(-np.pi, np.pi)
                xy = rng.uniform(-np.array(PACKED_HALF), PACKED_HALF)
                shape = affinity.translate(
                    affinity.rotate(footprint, yaw, origin=(0, 0), use_radians=True), *xy)
                if area.contains(shape) and all(
                        shape.distance(other) >= PACKED_GAP for other in placed):
                    placed.append(shape)
                    poses.append((xy, yaw))
                    break
            else:
                break
        if len(poses) == len(footprints):
            return poses
    return None


def _footprint_area(model: ObjectModel) -> float:
    return footprint_of(model.hulls).buffer(PACKED_GAP / 2).area


def _fits_area(model: ObjectModel) -> bool:
    box = footprint_of(model.hulls).minimum_rotated_rectangle
    x, y = box.exterior.coords.xy
    sides = sorted([math.dist((x[0], y[0]), (x[1], y[1])), math.dist((x[1], y[1]), (x[2], y[2]))])
    return sides[0] <= 2 * min(PACKED_HALF) and sides[1] <= 2 * max(PACKED_HALF)


def _in_table_frame(model: ObjectModel, pos, rot, table_z: float) -> list[np.ndarray]:
    """The object's hulls where it lies, in the table frame (table top at z = 0)."""
    shift = np.asarray(pos) - [0.0, 0.0, table_z]
    return [shift + np.asarray(h) @ np.asarray(rot).T for h in model.hulls]


def _grasps_where_lying(model: ObjectModel, pos, rot, hulls, hand: HandGeometry) -> list[tuple]:
    """``(xy, yaw, opening)`` (table frame) of the object's grasps for ``hand`` as it lies."""
    rot = np.asarray(rot)
    if rot[2, 2] >= np.cos(UPRIGHT_TILT):
        grasps = []
        for hint in hand_grasps(model, hand):
            centre = np.asarray(pos) + rot @ hint.position
            axis = rot @ np.array([np.cos(hint.yaw), np.sin(hint.yaw), 0.0])
            grasps.append((centre[:2], float(np.arctan2(axis[1], axis[0])), hint.opening))
        return grasps
    return [(h.position[:2], h.yaw, h.opening) for h in _derived(model.name, hulls, hand)]


def _derived(name: str, hulls, hand: HandGeometry) -> tuple:
    key = (name, b"".join(np.round(h, 6).tobytes() for h in hulls), hand)
    if key not in _DERIVED:
        if len(_DERIVED) >= 256:
            _DERIVED.pop(next(iter(_DERIVED)))
        _DERIVED[key] = derive_grasps(hulls, hand=hand)
    return _DERIVED[key]


_DERIVED: dict = {}  # grasps derived for an object as it lies, by its placed hulls and hand
