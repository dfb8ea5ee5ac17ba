"""The circle video's layout: tiles in their cells, one fixed camera that frames every path, and
each tile's title and errors drawn where they belong (rendered offscreen through ``MUJOCO_GL``)."""

import math

import mujoco
import numpy as np
import pytest

from ddmr_mj.mj.render import Actor, fixed_camera, make_renderer, qpos_from_poses, render_tiles, tile_grid
from ddmr_mj.reports.video import VideoTile, label_frames


@pytest.mark.parametrize("count", range(1, 10))
def test_tiles_fill_a_near_square_grid_with_a_cell_to_spare(count):
    rows, columns = tile_grid(count)
    assert rows * columns >= (count if count == 1 else count + 1)  # the legend's cell
    assert columns - rows in (0, 1) and (rows - 1) * columns < count + 1  # no empty row


def _projected(scene: mujoco.MjvScene, points: np.ndarray, aspect: float) -> np.ndarray:
    """Each 3D point's place in the view MuJoCo computed for ``scene``: (horizontal, vertical), each
    in [-1, 1] where the point is in view (as mjr_render renders a mono view: the average of the
    scene's two eyes, the frustum's width from the aspect)."""
    camera = mujoco.mjv_averageCamera(scene.camera[0], scene.camera[1])
    forward, up = np.array(camera.forward), np.array(camera.up)
    right = np.cross(forward, up)
    offset = points - np.array(camera.pos)
    depth = offset @ forward
    half_height = 0.5 * (camera.frustum_top - camera.frustum_bottom)
    centre = 0.5 * (camera.frustum_top + camera.frustum_bottom)
    horizontal = (offset @ right) / depth * camera.frustum_near - camera.frustum_center
    vertical = (offset @ up) / depth * camera.frustum_near - centre
    return np.column_stack([horizontal / (half_height * aspect), vertical / half_height])


@pytest.mark.parametrize("width, height, room", [(320, 240, 0.0), (320, 240, 0.15), (200, 200, 0.0), (120, 200, 0.1)])
def test_the_fixed_camera_frames_every_point_tightly(robot, width, height, room):
    """Checked against the camera MuJoCo builds from it (its position, axes and frustum)."""
    rng = np.random.default_rng(0)
    renderer = make_renderer(robot.model, width, height)
    data = mujoco.MjData(robot.model)
    try:
        for _ in range(5):
            spread = rng.normal(0.0, rng.uniform(0.2, 4.0), (40, 2)) * rng.uniform(0.2, 2.0, 2)
            points = np.column_stack([spread + rng.uniform(-9, 9, 2), rng.uniform(0.0, 0.5, 40)])
            renderer.update_scene(data, fixed_camera(robot.model, points, width / height, room))
            horizontal, vertical = _projected(renderer.scene, points, width / height).T
            assert np.abs(horizontal).max() <= 1 + 1e-6 and vertical.min() >= -1 - 1e-6  # in view (MuJoCo: float32)
            assert vertical.max() <= 1 - 2 * room + 1e-6  # below the free band
            # and as near as can be: three sides touch a point
            touching = [np.isclose(horizontal.max(), 1), np.isclose(horizontal.min(), -1)]
            touching += [np.isclose(vertical.max(), 1 - 2 * room), np.isclose(vertical.min(), -1)]
            assert sum(touching) >= 3
    finally:
        renderer.close()


def _line_actor(robot, frames: int, rgba, visible) -> Actor:
    pose = np.column_stack([np.linspace(0.0, 2.0, frames), np.zeros(frames), np.zeros(frames)])
    return Actor(qpos_from_poses(robot, pose, np.zeros((frames, 2))), rgba, np.asarray(visible, bool))


def test_each_tile_is_drawn_in_its_own_cell(robot):
    """Tile 0 a robot driving 2 m, tile 1 one stopped before the first frame (the floor and the
    reference alone, held); the spare cell of the 2 x 2 grid stays black."""
    frames = 4
    moving = _line_actor(robot, frames, (0.9, 0.2, 0.2, 1.0), [True] * frames)
    stopped = _line_actor(robot, frames, (0.2, 0.9, 0.2, 1.0), [False] * frames)
    reference = np.column_stack([np.linspace(-1.0, 3.0, 50), np.full(50, 0.5)])
    images = render_tiles(robot, [[moving], [stopped]], reference_xy=reference, width=128, height=96)
    assert len(images) == frames and images[0].shape == (96, 128, 3)
    first_tile = [image[:48, :64].astype(int) for image in images]
    second_tile = [image[:48, 64:] for image in images]
    assert np.abs(first_tile[-1] - first_tile[0]).mean() > 0.5  # the robot moved in its own cell
    assert all(np.array_equal(tile, second_tile[0]) for tile in second_tile) and second_tile[0].mean() > 10
    assert not np.array_equal(first_tile[0], second_tile[0])  # the stopped robot is not drawn
    assert not any(image[48:].any() for image in images)  # the spare row


def test_labels_show_the_time_in_the_spare_cell_and_each_tiles_errors_in_its_own():
    frames = [np.zeros((192, 256, 3), np.uint8)] * 2
    errors = [np.array([[0.01, 0.02], [0.5, math.nan]]), np.array([[0.03], [0.03]]), np.array([[0.0], [0.0]])]
    tiles = [VideoTile(f"law {j}", [], [(1.0, 0.5, 0.0, 1.0)] * e.shape[1], e) for j, e in enumerate(errors)]
    first, second = label_frames(frames, np.array([0.0, 0.04]), [("start 1", (1.0, 0.5, 0.0, 1.0))], tiles)
    cells = {
        "tile 0": np.s_[:96, :128],
        "tile 1": np.s_[:96, 128:],
        "tile 2": np.s_[96:, :128],
        "spare": np.s_[96:, 128:],
    }
    for name, cell in cells.items():
        assert first[cell].any(), name  # every cell has its text
    changed = {name for name, cell in cells.items() if not np.array_equal(first[cell], second[cell])}
    assert changed == {"tile 0", "spare"}  # tile 0's errors, and the time
