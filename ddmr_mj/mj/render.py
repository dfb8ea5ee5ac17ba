"""Offscreen MuJoCo frames of recorded runs: tiles of robots, analytic ghosts, trails and the reference.

The GL backend is fixed by ``MUJOCO_GL`` when ``mujoco`` is first imported (the CLI sets it from
``--renderer``); this module only reports clearly when that backend cannot make a context.

Every robot drawn is an :class:`Actor`: one recorded ``qpos`` per frame, a colour, and whether it
is solid (a MuJoCo run) or a ghost (the analytic plant's robot at the same time, placed from its
pose by :func:`qpos_from_poses`), drawn in one pale translucent colour whatever its run's. The
robots come in tiles (:func:`render_tiles`), one cascade each, so that two cascades from the same
start never cover each other; every tile is seen by the same fixed camera, which frames the
reference and every robot's whole path for the whole run. Each robot leaves a trail of its last
seconds on the floor. The frames are returned as arrays; :mod:`ddmr_mj.reports.video` labels them
and writes the file.
"""

from __future__ import annotations

import dataclasses
import math
import os

import mujoco
import numpy as np

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.mj.robot import RobotModel

_LINE = mujoco.mjtGeom.mjGEOM_LINE
_FLOOR_OFFSET = 0.003  # [m] lines sit just above the floor
_PIN = (0.15, 0.45)  # [m] height of the colour pin above each solid robot
GHOST_RGBA = (0.92, 0.92, 1.0, 0.35)  # every analytic robot, whatever its run's colour
CAMERA_ELEVATION = -65.0  # [deg] of the fixed camera, looking along +y
LABEL_ROOM = 36  # [px] kept free above the paths of each tile, for its label
# Software GL (Mesa) pays ~20 us for each line geom: 10 whole-run trails of 300 segments and a
# reference of 400 cost 60 % of a frame, and each tile draws its own. So the reference has 72
# segments, and each trail shows the robot's last TRAIL_FRAMES frames (6 s at 25 fps), a segment
# every TRAIL_STRIDE frames (anchored at the run's first frame, so that its points do not shift).
REFERENCE_SEGMENTS = 72
TRAIL_FRAMES = 150
TRAIL_STRIDE = 5
# Multisampling of the offscreen buffer: Mesa's 4x resolve cost a third of each frame; the lines
# are a little more jagged without it.
MULTISAMPLES = 0
# The built-in meshes of the primitives (slices and stacks of cylinders and spheres, quads per box
# side) drawn: each robot costs Mesa ~2 ms a tile at MuJoCo's default (28, 16, 4); at these the
# wheels are still round at a tile's size and a circle frame of three tiles takes ~25 % less.
MESH_QUALITY = (16, 8, 1)
SOLID_TINT = 0.6  # share of its run's colour in a MuJoCo robot's geoms (the ghost: GHOST_RGBA)


@dataclasses.dataclass(frozen=True)
class Actor:
    """One robot in the video."""

    qpos: np.ndarray  # (frames, nq)
    rgba: tuple[float, float, float, float]
    visible: np.ndarray  # (frames,) bool: False once a run has diverged
    ghost: bool = False  # drawn translucent (the analytic plant's robot)


def make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """An offscreen renderer of ``width`` x ``height`` px with :data:`MULTISAMPLES` and
    :data:`MESH_QUALITY` (``model`` is left as it was)."""
    quality = model.vis.quality
    kept = (quality.offsamples, quality.numslices, quality.numstacks, quality.numquads)
    # read once, when the context is made
    quality.offsamples, (quality.numslices, quality.numstacks, quality.numquads) = MULTISAMPLES, MESH_QUALITY
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as error:  # the GL backend's own exception types vary
        backend = os.environ.get("MUJOCO_GL", "default")
        raise DdmrError(
            f"renderer {backend!r} is not available here ({' '.join(str(error).split())}); "
            "try --renderer egl, --renderer osmesa, or --renderer none to skip the video"
        ) from None
    finally:
        quality.offsamples, quality.numslices, quality.numstacks, quality.numquads = kept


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


def tile_grid(count: int) -> tuple[int, int]:
    """(rows, columns) of the cells of a video of ``count`` tiles: one cell where there is one tile,
    else a near-square grid with at least one cell to spare (the legend's)."""
    if count < 1:
        raise DdmrError(f"a video needs at least one tile, got {count}")
    cells = count if count == 1 else count + 1
    columns = math.ceil(math.sqrt(cells))
    return math.ceil(cells / columns), columns


def fixed_camera(model: mujoco.MjModel, points: np.ndarray, aspect: float, room: float = 0.0) -> mujoco.MjvCamera:
    """The nearest free camera, azimuth 90 deg and :data:`CAMERA_ELEVATION`, whose view of width/height
    ``aspect`` holds every point of ``points`` (N, 3) [m], keeping a band of ``room`` of its height
    at the top free (a label's).

    With the orientation fixed, each side of the view is a plane through the camera, and a point is
    in view where it is on the inner side of all four: four linear constraints on the camera's
    position c, a_k . c <= min_p a_k . p. The nearest camera (c furthest along the view axis) is a
    vertex of that region, where three of the four hold with equality.
    """
    elevation, azimuth = math.radians(CAMERA_ELEVATION), math.radians(90.0)
    forward = np.array(
        [math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth), math.sin(elevation)]
    )
    up = np.array(
        [-math.sin(elevation) * math.cos(azimuth), -math.sin(elevation) * math.sin(azimuth), math.cos(elevation)]
    )
    right = np.cross(forward, up)
    vertical = math.tan(math.radians(0.5 * model.vis.global_.fovy))
    sides = np.array([
        aspect * vertical * forward - right,
        aspect * vertical * forward + right,
        (1.0 - 2.0 * room) * vertical * forward - up,
        vertical * forward + up,
    ])  # fmt: skip
    bounds = (points @ sides.T).min(axis=0)
    best = None
    for tight in ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)):
        corner = np.linalg.solve(sides[list(tight)], bounds[list(tight)])
        if np.all(sides @ corner <= bounds + 1e-9) and (best is None or corner @ forward > best @ forward):
            best = corner
    distance = -best[2] / forward[2]  # to where the view axis meets the floor
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.azimuth, camera.elevation = 90.0, CAMERA_ELEVATION
    camera.lookat[:] = best + distance * forward
    camera.distance = distance
    return camera


def render_tiles(
    robot: RobotModel,
    tiles: list[list[Actor]],
    *,
    reference_xy: np.ndarray,
    width: int = 640,
    height: int = 480,
    frames: range | None = None,
) -> list[np.ndarray]:
    """RGB frames (height, width, 3), one per recorded frame of the actors: tile ``j`` in cell ``j``
    of :func:`tile_grid` (row by row; a spare cell stays black), every tile seen by one
    :func:`fixed_camera` that frames the reference and every actor's path.

    Args:
        tiles: the robots of each tile; every actor holds the same number of frames.
        reference_xy: the reference path (N, 2) [m], drawn as a white line on the floor of every tile.
        frames: the frames drawn (default all; the camera frames every frame's paths either way, so
            that frames drawn in parts are those drawn whole).
    """
    model = robot.model
    rows, columns = tile_grid(len(tiles))
    tile_width, tile_height = width // columns, height // rows
    actors = [actor for tile in tiles for actor in tile]
    paths = _base_paths(robot, actors)
    camera = fixed_camera(model, _extent(robot, reference_xy, actors, paths), tile_width / tile_height,
                          min(0.3, LABEL_ROOM / tile_height))  # fmt: skip
    reference_points = _floor(reference_xy[:: max(1, len(reference_xy) // REFERENCE_SEGMENTS)])
    datas = [mujoco.MjData(model) for _ in actors]
    offsets = np.cumsum([0] + [len(tile) for tile in tiles])
    renderer = make_renderer(model, tile_width, tile_height)
    images, pictures = [], [None] * len(tiles)
    try:
        for f in range(paths.shape[1]) if frames is None else frames:
            canvas = np.zeros((height, width, 3), np.uint8)
            for j in range(len(tiles)):
                shown = [i for i in range(offsets[j], offsets[j + 1]) if actors[i].visible[f]]
                if shown or pictures[j] is None:  # a tile whose robots have all diverged holds its last picture
                    drawn = [(actors[i], datas[i], paths[i]) for i in shown]
                    pictures[j] = _tile_picture(renderer, robot, camera, drawn, f, reference_points, datas[offsets[j]])
                row, column = divmod(j, columns)
                canvas[row * tile_height : (row + 1) * tile_height, column * tile_width : (column + 1) * tile_width] = (
                    pictures[j]
                )
            images.append(canvas)
    finally:
        renderer.close()
    return images


def _extent(robot: RobotModel, reference_xy: np.ndarray, actors: list[Actor], paths: np.ndarray) -> np.ndarray:
    """Points (N, 3) [m] a view must hold: the reference, and round every robot's path while it is
    shown its footprint (1.2 of its half track each way) and the top of its pin."""
    pad = 1.2 * robot.params.half_track
    shown = np.vstack([path[actor.visible] for actor, path in zip(actors, paths)])
    around = [shown + pad * np.array(direction) for direction in ((1, 0), (-1, 0), (0, 1), (0, -1))]
    floor = np.vstack([reference_xy, *around])
    return np.vstack(
        [np.column_stack([floor, np.zeros(len(floor))]), np.column_stack([shown, np.full(len(shown), _PIN[1])])]
    )


def _base_paths(robot: RobotModel, actors: list[Actor]) -> np.ndarray:
    """The floor position [m] of each actor's base body at each of its frames, (actors, frames, 2)."""
    data = mujoco.MjData(robot.model)
    paths = np.empty((len(actors), len(actors[0].qpos), 2))
    for actor, path in zip(actors, paths):
        for f, qpos in enumerate(actor.qpos):
            data.qpos[:] = qpos
            mujoco.mj_kinematics(robot.model, data)
            path[f] = data.xpos[robot.base_body_id][:2]
    return paths


def _tile_picture(renderer, robot: RobotModel, camera, drawn, frame: int, reference_points, empty) -> np.ndarray:
    """One tile at ``frame``: the actors ``drawn`` (actor, its MjData, its path (frames, 2)) with
    their trails, over the reference; with none, the floor and the reference (``empty`` an MjData)."""
    model = robot.model
    for actor, data, _ in drawn:
        data.qpos[:] = actor.qpos[frame]
        mujoco.mj_kinematics(model, data)
    if drawn:
        renderer.update_scene(drawn[0][1], camera)
    else:  # diverged from the first frame on
        mujoco.mjv_updateScene(model, empty, mujoco.MjvOption(), None, camera, mujoco.mjtCatBit.mjCAT_STATIC,
                               renderer.scene)  # fmt: skip
    start = max(0, frame - TRAIL_FRAMES)
    start += -start % TRAIL_STRIDE  # anchored at the first frame: a trail's points do not shift
    trails = [np.vstack([path[start:frame:TRAIL_STRIDE], path[frame : frame + 1]]) for _, _, path in drawn]
    _draw(
        renderer.scene,
        model,
        robot.base_body_id,
        [(actor, data, trail) for (actor, data, _), trail in zip(drawn, trails)],
    )
    _add_polyline(renderer.scene, reference_points, (1.0, 1.0, 1.0, 0.8), 3.0)
    return renderer.render()


def _draw(scene: mujoco.MjvScene, model, base: int, shown) -> None:
    """The actors ``shown`` (actor, data, trail (N, 2)) after the first (whose geoms ``update_scene``
    put in), their trails and pins."""
    # Software GL (Mesa) pays for each shadow and reflection pass: about 4x per frame.
    scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
    option, perturb = mujoco.MjvOption(), mujoco.MjvPerturb()
    for n, (actor, data, trail) in enumerate(shown):
        start = 0 if n == 0 else scene.ngeom
        if n > 0:
            mujoco.mjv_addGeoms(model, data, option, perturb, mujoco.mjtCatBit.mjCAT_DYNAMIC, scene)
        tint = np.asarray(actor.rgba[:3], np.float32)
        for geom in scene.geoms[start : scene.ngeom]:
            if geom.category == mujoco.mjtCatBit.mjCAT_DYNAMIC:
                if actor.ghost:
                    geom.rgba[:] = GHOST_RGBA
                else:
                    geom.rgba[:3] = (1 - SOLID_TINT) * geom.rgba[:3] + SOLID_TINT * tint
        if not actor.ghost:  # a ghost's path is its robot's where they agree: it leaves none
            xy = data.xpos[base][:2]
            _add_polyline(scene, _floor(trail), (*actor.rgba[:3], 0.9), 2.0)
            _add_polyline(scene, np.array([[*xy, _PIN[0]], [*xy, _PIN[1]]]), actor.rgba, 6.0)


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
