"""Offscreen MuJoCo frames of recorded runs: several robots, translucent ghosts, trails and the reference.

The GL backend is fixed by ``MUJOCO_GL`` when ``mujoco`` is first imported (the CLI sets it from
``--renderer``); this module only reports clearly when that backend cannot make a context.

Every robot drawn is an :class:`Actor`: one recorded ``qpos`` per frame, a colour, and whether it
is solid (a MuJoCo run) or a translucent ghost (the analytic plant's robot at the same time,
placed from its pose by :func:`qpos_from_poses`). The first actor's ``MjData`` opens the scene,
the others are added with ``mjv_addGeoms``; each leaves a trail of its last seconds on the floor. The
frames are returned as arrays; :mod:`ddmr_mj.reports.video` labels them and writes the file.
"""

from __future__ import annotations

import dataclasses
import os

import mujoco
import numpy as np

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.mj.robot import RobotModel

_LINE = mujoco.mjtGeom.mjGEOM_LINE
_FLOOR_OFFSET = 0.003  # [m] lines sit just above the floor
_PIN = (0.15, 0.45)  # [m] height of the colour pin above each solid robot
GHOST_ALPHA = 0.3
# Software GL (Mesa) pays ~20 us for each line geom: 10 whole-run trails of 300 segments and a
# reference of 400 cost 60 % of a frame. So the reference has 120 segments, and each trail shows the
# robot's last TRAIL_FRAMES frames (6 s at 25 fps), a segment every TRAIL_STRIDE frames (anchored
# at the run's first frame, so that its points do not shift from frame to frame).
REFERENCE_SEGMENTS = 120
TRAIL_FRAMES = 150
TRAIL_STRIDE = 3
# Multisampling of the offscreen buffer: Mesa's 4x resolve cost a third of each frame; the lines
# are a little more jagged without it.
MULTISAMPLES = 0


@dataclasses.dataclass(frozen=True)
class Actor:
    """One robot in the video."""

    qpos: np.ndarray  # (frames, nq)
    rgba: tuple[float, float, float, float]
    visible: np.ndarray  # (frames,) bool: False once a run has diverged
    ghost: bool = False  # drawn translucent (the analytic plant's robot)


def make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """An offscreen renderer of ``width`` x ``height`` px with :data:`MULTISAMPLES` (``model`` is left as it was)."""
    samples = model.vis.quality.offsamples
    model.vis.quality.offsamples = MULTISAMPLES  # read once, when the context is made
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as error:  # the GL backend's own exception types vary
        backend = os.environ.get("MUJOCO_GL", "default")
        raise DdmrError(
            f"renderer {backend!r} is not available here ({' '.join(str(error).split())}); "
            "try --renderer egl, --renderer osmesa, or --renderer none to skip the video"
        ) from None
    finally:
        model.vis.quality.offsamples = samples


def qpos_from_poses(robot: RobotModel, pose: np.ndarray, wheel_angles: np.ndarray) -> np.ndarray:
    """qpos (T, nq) of the robot with P at ``pose`` (T, 3) [m, rad] and its wheels turned by ``wheel_angles`` (T, 2) [rad]."""
    qpos = np.tile(robot.home_qpos, (len(pose), 1))
    q = robot.base_qpos_address
    angles = np.nan_to_num(wheel_angles)
    for k, (x, y, theta) in enumerate(pose):
        if not np.all(np.isfinite((x, y, theta))):
            continue
        quat, rotation = robot.base_orientation(theta)
        offset = rotation @ robot.axle_midpoint
        qpos[k, q : q + 3] = [x - offset[0], y - offset[1], robot.base_height]
        qpos[k, q + 3 : q + 7] = quat
    for column, wheel in enumerate(robot.wheels):
        qpos[:, robot.model.jnt_qposadr[wheel.joint_id]] += wheel.sign * angles[:, column]
    return qpos


class _FollowCamera:
    """A free camera that eases towards keeping every robot and the reference in view."""

    EASE = 0.1  # share of the remaining distance closed per frame

    def __init__(self, reference_xy: np.ndarray):
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.azimuth, self.camera.elevation = 90.0, -60.0
        self._bounds = np.vstack([reference_xy.min(axis=0), reference_xy.max(axis=0)])
        self._minimum = max(3.0, 1.2 * float(np.max(np.ptp(reference_xy, axis=0))))
        self._lookat, self._distance = None, None

    def follow(self, positions_xy: np.ndarray) -> mujoco.MjvCamera:
        points = np.vstack([positions_xy, self._bounds])
        target = np.append(0.5 * (points.min(axis=0) + points.max(axis=0)), 0.0)
        wanted = max(self._minimum, 2.0 * float(np.max(points.max(axis=0) - points.min(axis=0))))
        if self._lookat is None:
            self._lookat, self._distance = target, wanted
        self._lookat = self._lookat + self.EASE * (target - self._lookat)
        self._distance = self._distance + self.EASE * (wanted - self._distance)
        self.camera.lookat[:], self.camera.distance = self._lookat, self._distance
        return self.camera


def render_frames(
    robot: RobotModel, actors: list[Actor], *, reference_xy: np.ndarray, width: int = 640, height: int = 480
) -> list[np.ndarray]:
    """RGB frames (height, width, 3), one per recorded frame of the actors.

    Args:
        actors: the robots to draw; all hold the same number of frames.
        reference_xy: the reference path (N, 2) [m], drawn as a white line on the floor.
    """
    model = robot.model
    frames = len(actors[0].qpos)
    renderer = make_renderer(model, width, height)
    datas = [mujoco.MjData(model) for _ in actors]
    camera = _FollowCamera(reference_xy)
    reference_points = _floor(reference_xy[:: max(1, len(reference_xy) // REFERENCE_SEGMENTS)])
    trails = [[] for _ in actors]
    images = []
    try:
        for f in range(frames):
            shown = [i for i, actor in enumerate(actors) if actor.visible[f]]
            for i in shown:
                datas[i].qpos[:] = actors[i].qpos[f]
                mujoco.mj_kinematics(model, datas[i])
                trails[i].append(datas[i].xpos[robot.base_body_id][:2].copy())
            positions = np.array([datas[i].xpos[robot.base_body_id][:2] for i in shown]).reshape(-1, 2)
            view = camera.follow(positions)
            if not shown:  # every robot has diverged: hold the last picture
                images.append(images[-1] if images else renderer.render())
                continue
            renderer.update_scene(datas[shown[0]], view)
            _draw(
                renderer.scene, model, robot.base_body_id, [(actors[i], datas[i], trails[i]) for i in shown], shown[0]
            )
            _add_polyline(renderer.scene, reference_points, (1.0, 1.0, 1.0, 0.8), 3.0)
            images.append(renderer.render())
    finally:
        renderer.close()
    return images


def _draw(scene: mujoco.MjvScene, model, base: int, shown, first_index: int) -> None:
    """The actors after the first (whose geoms ``update_scene`` put in), their trails and pins."""
    # Software GL (Mesa) pays for each shadow and reflection pass: about 4x per frame.
    scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
    option, perturb = mujoco.MjvOption(), mujoco.MjvPerturb()
    for n, (actor, data, trail) in enumerate(shown):
        start = 0 if n == 0 else scene.ngeom
        if n > 0:
            mujoco.mjv_addGeoms(model, data, option, perturb, mujoco.mjtCatBit.mjCAT_DYNAMIC, scene)
        if actor.ghost:
            for geom in scene.geoms[start : scene.ngeom]:
                if geom.category == mujoco.mjtCatBit.mjCAT_DYNAMIC:
                    geom.rgba[:3] = 0.5 * np.asarray(geom.rgba[:3]) + 0.5 * np.asarray(actor.rgba[:3])
                    geom.rgba[3] = GHOST_ALPHA
        rgba = (*actor.rgba[:3], 0.45 if actor.ghost else 0.9)
        _add_polyline(scene, _floor(np.array(_recent(trail))), rgba, 2.0)
        if not actor.ghost:
            xy = data.xpos[base][:2]
            _add_polyline(scene, np.array([[*xy, _PIN[0]], [*xy, _PIN[1]]]), actor.rgba, 6.0)


def _recent(trail: list) -> list:
    """The points of ``trail`` drawn: its last :data:`TRAIL_FRAMES`, every :data:`TRAIL_STRIDE`-th, and the newest."""
    start = max(0, len(trail) - TRAIL_FRAMES)
    start += -start % TRAIL_STRIDE
    return trail[start::TRAIL_STRIDE] + [trail[-1]]


def _floor(xy: np.ndarray) -> np.ndarray:
    return np.column_stack([xy, np.full(len(xy), _FLOOR_OFFSET)])


_ZERO3, _IDENTITY = np.zeros(3), np.eye(3).ravel()


def _add_polyline(scene: mujoco.MjvScene, points: np.ndarray, rgba, width: float) -> None:
    colour = np.asarray(rgba, np.float32)
    for start, end in zip(points[:-1], points[1:]):
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, _LINE, _ZERO3, _ZERO3, _IDENTITY, colour)
        mujoco.mjv_connector(geom, _LINE, width, start, end)
        geom.category = mujoco.mjtCatBit.mjCAT_DECOR
        scene.ngeom += 1
