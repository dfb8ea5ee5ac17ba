"""Offscreen MuJoCo frames of recorded runs, with the reference path drawn into the scene.

The GL backend is fixed by ``MUJOCO_GL`` when ``mujoco`` is first imported (the CLI sets it from
``--renderer``); this module only reports clearly when that backend cannot make a context.
Several robots (one recorded ``qpos`` each) are drawn into one scene with ``mjv_addGeoms``.
The frames are returned as arrays; :mod:`ddmr_mj.reports.video` writes them to a file.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.mj.robot import RobotModel

ROBOT_COLOURS = ((0.85, 0.25, 0.2, 1.0), (0.2, 0.55, 0.85, 1.0), (0.3, 0.75, 0.3, 1.0), (0.9, 0.6, 0.1, 1.0))


def make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as error:  # the GL backend's own exception types vary
        backend = os.environ.get("MUJOCO_GL", "default")
        raise DdmrError(
            f"renderer {backend!r} is not available here ({' '.join(str(error).split())}); "
            "try --renderer egl, --renderer osmesa, or --renderer none to skip the video"
        ) from None


KIND = mujoco.mjtGeom.mjGEOM_LINE


def _add_polyline(scene: mujoco.MjvScene, points: np.ndarray, rgba, width: float) -> None:
    for start, end in zip(points[:-1], points[1:]):
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, KIND, np.zeros(3), np.zeros(3), np.eye(3).ravel(), np.asarray(rgba, np.float32))
        mujoco.mjv_connector(geom, KIND, width, start, end)
        geom.category = mujoco.mjtCatBit.mjCAT_DECOR
        scene.ngeom += 1


class _FollowCamera:
    """A free camera that eases towards keeping every robot and the reference in view."""

    EASE = 0.1  # share of the remaining distance closed per frame

    def __init__(self, reference_xy: np.ndarray):
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.azimuth, self.camera.elevation = 90.0, -50.0
        self._bounds = np.vstack([reference_xy.min(axis=0), reference_xy.max(axis=0)])
        self._lookat, self._distance = None, None

    def follow(self, positions_xy: np.ndarray) -> mujoco.MjvCamera:
        points = np.vstack([positions_xy, self._bounds])
        target = np.append(0.5 * (points.min(axis=0) + points.max(axis=0)), 0.0)
        wanted = max(3.0, 1.5 * float(np.max(points.max(axis=0) - points.min(axis=0))))
        if self._lookat is None:
            self._lookat, self._distance = target, wanted
        self._lookat = self._lookat + self.EASE * (target - self._lookat)
        self._distance = self._distance + self.EASE * (wanted - self._distance)
        self.camera.lookat[:], self.camera.distance = self._lookat, self._distance
        return self.camera


def render_frames(
    robot: RobotModel,
    snapshots: np.ndarray,
    *,
    reference_xy: np.ndarray,
    valid: np.ndarray | None = None,
    width: int = 640,
    height: int = 480,
) -> list[np.ndarray]:
    """RGB frames (height, width, 3) of ``snapshots`` (frames, robots, nq), one per snapshot.

    A coloured pin above each robot tells the runs apart; the white line is the reference.

    Args:
        reference_xy: the reference path (N, 2) [m], drawn on the floor.
        valid: (frames, robots) booleans; a robot is not drawn where False (e.g. after MuJoCo
            flagged its state unstable).
    """
    model = robot.model
    frames, robots = snapshots.shape[:2]
    valid = np.ones((frames, robots), bool) if valid is None else valid
    renderer = make_renderer(model, width, height)
    datas = [mujoco.MjData(model) for _ in range(robots)]
    camera = _FollowCamera(reference_xy)
    floor_reference = np.column_stack([reference_xy, np.full(len(reference_xy), 0.003)])
    reference_points = floor_reference[:: max(1, len(floor_reference) // 400)]
    images = []
    try:
        for f in range(frames):
            shown = [i for i in range(robots) if valid[f, i]]
            for i in shown:
                datas[i].qpos[:] = snapshots[f, i]
                mujoco.mj_kinematics(model, datas[i])
            positions = np.array([datas[i].xpos[robot.base_body_id][:2] for i in shown]).reshape(-1, 2)
            view = camera.follow(positions)
            if not shown:  # every robot has diverged: hold the last picture
                images.append(images[-1] if images else renderer.render())
                continue
            renderer.update_scene(datas[shown[0]], view)
            _draw(renderer.scene, model, [datas[i] for i in shown], shown, robot.base_body_id, reference_points)
            images.append(renderer.render())
    finally:
        renderer.close()
    return images


def _draw(scene, model, datas, indices, base: int, reference_points) -> None:
    """Every robot after the first, the reference line and a coloured pin per robot, into ``scene``."""
    # Software GL (Mesa) pays for each shadow and reflection pass: about 4x per frame.
    scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
    option, perturb = mujoco.MjvOption(), mujoco.MjvPerturb()
    for data in datas[1:]:
        mujoco.mjv_addGeoms(model, data, option, perturb, mujoco.mjtCatBit.mjCAT_DYNAMIC, scene)
    _add_polyline(scene, reference_points, (1.0, 1.0, 1.0, 0.8), 3.0)
    for i, data in zip(indices, datas):
        marker = np.array([data.xpos[base][:2], data.xpos[base][:2]])
        _add_polyline(scene, np.column_stack([marker, [0.15, 0.45]]), ROBOT_COLOURS[i % len(ROBOT_COLOURS)], 6.0)
