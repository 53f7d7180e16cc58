"""The PyramidGraspClutter-v0 environment: clear a cluttered table, one grasp at a time."""

from __future__ import annotations

from gymnasium.utils import EzPickle

from grasp_env.env import GraspEnv
from grasp_env.robots import DEFAULT_ROBOT, Robot
from grasp_env.tasks.clutter import ClutterTask


class PyramidGraspClutterEnv(GraspEnv, EzPickle):
    """Clear a cluttered table with a parallel-jaw robot, from simulated Kinect frames.

    ## Description
    The table, Kinect and robot of ``PyramidGrasp-v0``, with ``n_objects`` objects in a
    pile or packed layout (VGN's clutter-removal protocol, see :mod:`grasp_env.tasks.clutter`:
    the rules are :class:`~grasp_env.tasks.clutter.ClutterTask`'s).
    Every step is one grasp attempt planned on the latest frame; a lifted object is taken
    out of the scene, the others stay where the attempt left them, and the next frame is
    rendered from there, so an episode is closed-loop over the scene.

    ## Action Space
    As ``PyramidGrasp-v0``: one grasp rectangle ``[cx, cy, angle, width, height]``.

    ## Observation Space
    As ``PyramidGrasp-v0`` (``rgb``, ``depth``, ``intrinsics``); ``step`` returns the frame
    of the scene *after* the attempt (the next one to plan on).

    ## Rewards
    1.0 for every attempt that lifts an object 5 cm and holds it, else 0.0.

    ## Starting State
    ``layout="pile"``: the objects are dropped one by one at random orientations into a
    26 x 26 cm box at the table centre, the box is taken away and they settle.
    ``layout="packed"``: they stand in their resting pose at random positions and yaws in
    a 36 x 30 cm area, at least 1 cm apart. The objects are drawn (seeded) from
    ``objects``; the robot waits out of view.

    ## Episode End
    ``terminated`` when no object is left on the table. ``truncated`` after
    ``max_attempts`` attempts or ``max_consecutive_failures`` failed attempts in a row.
    An object that leaves the workspace (off the table, out of view or reach) is taken
    out and counted in ``objects_fallen``.

    ## Info
    ``step``: ``success``, ``grasped_object`` (the name of the object both pads closed on,
    or None), ``objects_remaining``, ``objects_fallen`` (so far this episode), ``failure``
    (None or a reason of ``PyramidGrasp-v0``; ``collision`` covers neighbours), ``grasped``,
    ``lift_height``, ``grasp_pose``, ``attempts``, ``settled`` (whether every object had
    come to rest when the frame was taken, within 2 s: a ball may still roll), ``timing``
    (``execute_s``, ``sim_steps`` of the attempt, ``settle_s`` and ``render_s`` of the next
    frame); at the episode's end
    also ``grasp_success_rate`` (successes / attempts) and ``declutter_rate`` (objects
    removed by grasping / objects on the table when the round starts, VGN's "percent
    cleared"; one that fell off while the pile settled never was). ``reset``: ``objects``
    (the names, in the order the reference owners index), ``objects_remaining``,
    ``objects_fallen``, ``settled``, ``robot``, ``camera_pose``, ``timing``. ``failure`` is a
    :class:`grasp_env.tasks.base.Failure` (a ``str`` enum) and ``timing`` also holds
    ``motion_seconds``, the simulated seconds of the attempt's grasp motion.

    ## Arguments
    - ``layout``: ``"pile"`` (default) or ``"packed"``.
    - ``n_objects``: objects at the start (default 5).
    - ``objects``: ``"catalogue"`` (default: every built-in object) or any spec of
      :func:`grasp_env.objects.splits.resolve_objects` (``"paper"``, ``"ycb"``,
      ``"train"``, ``"test"``, ``"gen:<seed>"``, names, mesh paths, a list of them). A round
      draws distinct ones where there are enough. ``object=`` (one name) is the same as
      ``objects=[object]``.
    - ``max_attempts``: default ``n_objects + 2``.
    - ``max_consecutive_failures``: default 2.
    - ``depth_noise``, ``render_mode``, ``camera_jitter``, ``randomize``, ``robot``: as
      ``PyramidGrasp-v0`` (the randomization is drawn at each reset and holds for the round;
      ``info["randomization"]`` records it).

    A request that cannot be met (an unknown object or a broken mesh, more objects than
    the layout holds, a bad number) raises ``ValueError`` here, before any simulation.

    ## Version History
    - v0: initial release.
    """

    def __init__(
        self,
        layout: str = "pile",
        n_objects: int = 5,
        objects="catalogue",
        max_attempts: int | None = None,
        max_consecutive_failures: int = 2,
        depth_noise: str = "kinect",
        render_mode: str | None = None,
        camera_jitter: bool = True,
        randomize: str | dict = "none",
        robot: str | Robot = DEFAULT_ROBOT,
        object: str | None = None,  # noqa: A002 - the single env's argument name
    ):
        EzPickle.__init__(self, layout, n_objects, objects, max_attempts,
                          max_consecutive_failures, depth_noise, render_mode, camera_jitter,
                          randomize, robot, object)
        if object is not None:
            if objects != "catalogue":
                raise ValueError("give object= or objects=, not both")
            objects = [object]
        task = ClutterTask(layout, n_objects, objects, max_attempts, max_consecutive_failures)
        super().__init__(task, depth_noise=depth_noise, render_mode=render_mode,
                         camera_jitter=camera_jitter, randomize=randomize, robot=robot)
        # Every object loads (and so is checked) and the round must fit, before any reset.
        task.check_fits([self.model_of(name) for name in task.bodies])

    def reference_rectangles(self, with_owners: bool = True):
        """Image rectangles of known-good grasps on every object still on the table, best
        first (:func:`grasp_env.tasks.clutter.reference_rectangles`: checked against the
        neighbours where they lie), from the simulator's ground truth.

        Returns ``(rects, owners)``: ``(N, 5)`` float32 rectangles and the ``(N,)`` index of
        the object of each, into ``reset``'s ``info["objects"]``; only the rectangles with
        ``with_owners=False``.
        """
        return super().reference_rectangles(with_owners)

    def execute_rectangle(self, rectangle) -> dict:
        """Execute one rectangle on the current frame's scene without advancing the episode
        (the state is restored first, so many rectangles can be tried on one frame, as the
        dataset generator does). Returns the attempt's part of :meth:`step`'s ``info``."""
        return super().execute_rectangle(rectangle)
