"""The paper's task: one object on the table, one grasp per episode (``PyramidGrasp-v0``)."""

from __future__ import annotations

import functools
from collections.abc import Sequence

import mujoco
import numpy as np

from grasp_env.geometry.grasp_pose import pose_to_rectangle
from grasp_env.hand import HandGeometry
from grasp_env.hand_mjcf import reference_hand
from grasp_env.objects import ObjectModel
from grasp_env.objects.grasp_hints import hand_grasps, reference_opening, seen_surface_heights
from grasp_env.robots.motion import check_duration, warning_summary
from grasp_env.tasks.base import (
    AfterAttempt,
    EpisodeRecord,
    Outcome,
    Simulation,
    success_reward,
)

SETTLE_SECONDS = 0.5  # default simulated time the object settles before the frame
MAX_SETTLE_SECONDS = 10 * SETTLE_SECONDS  # longer is refused: MuJoCo's C loop cannot be stopped


class SingleObjectTask:
    """One object on the table, one grasp per episode (the paper's setting).

    Args:
        object_choices: Names (or mesh paths) of the objects an episode may hold; each
            reset draws one uniformly.
        spawn_half_extent: The object's centre is placed uniformly in this ``(x, y)`` box
            around the table centre (metres), with a uniformly random yaw.
        spawn_drop: Objects start this far above the table and settle.
        settle_seconds: Simulated time physics settles the object before the frame, at
            most :data:`MAX_SETTLE_SECONDS`.
    """

    scene_box = None

    def __init__(self, object_choices: Sequence[str],
                 spawn_half_extent=(0.10, 0.07), spawn_drop: float = 0.003,
                 settle_seconds: float = SETTLE_SECONDS):
        if not object_choices:
            raise ValueError("a task needs at least one object to choose from")
        self.object_choices = tuple(object_choices)
        self.object_names = self.object_choices
        self.spawn_half_extent = np.asarray(spawn_half_extent, dtype=np.float64)
        self.spawn_drop = float(spawn_drop)
        self._drawn: str | None = None
        self.settle_seconds = check_duration("settle_seconds", settle_seconds,
                                             MAX_SETTLE_SECONDS)

    # -- the episode's scene -------------------------------------------------------------
    def scene_objects(self, rng: np.random.Generator) -> tuple[str, ...]:
        """The drawn object: a scene of its own (one compiled scene per object)."""
        self._drawn = self.object_choices[int(rng.integers(len(self.object_choices)))]
        return (self._drawn,)

    def spawn(self, scene, data: mujoco.MjData, rng: np.random.Generator) -> None:
        """Place the scene's objects (qpos, qvel) for physics to settle."""
        for obj in scene.objects:
            xy = rng.uniform(-self.spawn_half_extent, self.spawn_half_extent)
            yaw = rng.uniform(-np.pi, np.pi)
            data.qpos[obj.qpos] = [
                xy[0], xy[1], scene.table_z + self.spawn_drop, np.cos(yaw / 2), 0.0, 0.0,
                np.sin(yaw / 2),
            ]  # fmt: skip
            data.qvel[obj.qvel] = 0.0

    def initialize_episode(self, sim: Simulation, rng: np.random.Generator) -> dict:
        """Spawn the object and let it settle for :attr:`settle_seconds`."""
        scene, data = sim.scene, sim.data
        model = scene.model
        self.spawn(scene, data, rng)
        mujoco.mj_forward(model, data)
        mujoco.mj_step(model, data, nstep=max(1, round(self.settle_seconds / model.opt.timestep)))
        if np.any(data.warning.number) or not np.all(np.isfinite(data.qpos)):
            raise RuntimeError(f"objects {[self._drawn]} did not settle: "
                               f"{warning_summary(data)}")
        return {"object": self._drawn}

    # -- the rules ---------------------------------------------------------------------------
    def attempt_info(self, info: dict, outcome: Outcome | None, sim: Simulation) -> dict:
        """``info`` with ``object``: the episode's object, as it was named."""
        del outcome, sim
        return {**info, "object": self._drawn}

    @staticmethod
    def after_attempt(sim: Simulation, outcome: Outcome | None, info: dict) -> AfterAttempt:
        """One grasp per episode: it ends, 1 for a success, else 0; the scene stays."""
        del sim, info
        return AfterAttempt(reward=success_reward(outcome), terminated=True)

    # -- ground truth ------------------------------------------------------------------------
    def reference_rectangles(self, sim: Simulation,
                             record: EpisodeRecord) -> tuple[np.ndarray, np.ndarray]:
        """:func:`reference_rectangles` of the episode's objects at the frame."""
        depth = record.obs["depth"]
        return reference_rectangles(
            [sim.model_of(name) for name in record.objects], record.object_poses,
            record.obs["intrinsics"], record.camera_pose, (depth.shape[1], depth.shape[0]),
            sim.hand)


def reference_rectangles(
    models: Sequence[ObjectModel],
    poses: Sequence[tuple[np.ndarray, np.ndarray]],
    intrinsics: np.ndarray,
    camera_pose: np.ndarray,
    image_size: tuple[int, int],
    hand: HandGeometry | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Image rectangles of the objects' known-good grasps from their settled poses.

    The grasps are each object's :attr:`~grasp_env.objects.ObjectModel.grasps` as ``hand``
    can make them (:func:`~grasp_env.objects.grasp_hints.hand_grasps`: checked against
    collision on the way down and best first), so an object's first rectangle is its best.
    Each is projected at the height of the surface the grasp rule will read under it, so the
    motion measures the width the check assumed.

    Args:
        models: The scene's objects.
        poses: Each object's settled ``(position, rotation matrix)``.
        intrinsics, camera_pose: The true camera.
        image_size: ``(width, height)``; grasps centred outside the image are dropped.
        hand: The robot's hand; None: the default robot's.

    Returns:
        ``(N, 5)`` float32 rectangles and the ``(N,)`` index of the object of each.
    """
    hand = reference_hand() if hand is None else hand
    width, height = image_size
    rects, owners = [], []
    for index, (model, (pos, rot)) in enumerate(zip(models, poses, strict=True)):
        grasps = hand_grasps(model, hand)
        for hint, surface in zip(grasps, _surface_heights(model, grasps, hand), strict=True):
            centre = pos + rot @ np.array([*hint.position[:2], surface])
            axis = rot @ np.array([np.cos(hint.yaw), np.sin(hint.yaw), 0.0])
            yaw = float(np.arctan2(axis[1], axis[0]))
            rect = pose_to_rectangle(
                centre, yaw, float(reference_opening(hint.opening, hand)), hand.pad_length,
                intrinsics, camera_pose,
            )
            if 0 <= rect[0] < width and 0 <= rect[1] < height:
                rects.append(rect)
                owners.append(index)
    return (np.array(rects, dtype=np.float32).reshape(-1, 5),
            np.array(owners, dtype=np.int64))


@functools.lru_cache(maxsize=64)
def _surface_heights(model: ObjectModel, grasps, hand: HandGeometry) -> tuple[float, ...]:
    """Where the depth rule finds the surface under each of ``grasps`` (object frame);
    computed once per model and hand (both immutable)."""
    return seen_surface_heights(model.hulls, grasps, hand)
