"""MP4 files from rendered tiles: titles, errors, a legend and the simulated time drawn on, written by mediapy.

mediapy needs an ffmpeg binary; the imageio-ffmpeg wheel ships one, so no system package is
needed. The text is drawn with Pillow (a dependency of matplotlib) in its built-in font.
"""

from __future__ import annotations

import dataclasses
import pathlib
import signal

import numpy as np

from ddmr_mj.core.errors import DdmrError

_LINE = 14  # [px] between text lines
# A video is rendered in this many parts of consecutive frames, a worker process each, then joined
# (:func:`join_video`): the circle experiment's physics leaves one core free while it runs, its
# figures both. A fixed number, not the machine's cores, so that the file's bytes do not depend on them.
VIDEO_PARTS = 2


@dataclasses.dataclass(frozen=True)
class VideoTile:
    """One tile of a video: a cascade's robots, and how far each MuJoCo robot is from the reference."""

    title: str
    actors: list  # ddmr_mj.mj.render.Actor, each with its qpos per frame
    colours: list[tuple[float, ...]]  # rgba of each MuJoCo robot, in the order of errors' columns
    errors: np.ndarray  # (frames, len(colours)): each MuJoCo robot's position error [m] (NaN once stopped)


def label_frames(
    frames: list[np.ndarray], times: np.ndarray, legend: list[tuple[str, tuple[float, ...]]], tiles: list[VideoTile]
) -> list[np.ndarray]:
    """Each frame with its text: in each tile's top left its title and each MuJoCo robot's current
    position error in its colour; the time and ``legend`` (text, rgba) in the spare cell of the
    grid (:func:`~ddmr_mj.mj.render.tile_grid`), or for one tile at its bottom left.

    Each box, its heading and its colour keys are drawn once; a frame gets the boxes pasted and only
    its numbers drawn (what changes from frame to frame)."""
    from PIL import Image, ImageDraw

    from ddmr_mj.mj.render import tile_grid

    if not frames:
        return []
    rows, columns = tile_grid(len(tiles))
    height, width = frames[0].shape[:2]
    cell_width, cell_height = width // columns, height // rows
    if len(tiles) > 1:
        row, column = divmod(len(tiles), columns)
        corner = (column * cell_width + 6, row * cell_height + 6)
    else:
        corner = (6, height - 6 - _LINE * (len(legend) + 1))
    measure = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    # the legend: its lines under a heading left blank for the time
    key, _ = _box(
        measure, "t = 000.00 s", [[(text, rgba)] for text, rgba in legend], draw_heading=False, draw_entries=True
    )
    boxes = [(key, corner, [])]
    for j, tile in enumerate(tiles):  # a tile: its title, and a slot for each robot's error after its key
        row, column = divmod(j, columns)
        box, slots = _box(
            measure,
            tile.title,
            [[(_WIDEST_ERROR, rgba) for rgba in tile.colours]],
            draw_heading=True,
            draw_entries=False,
        )
        boxes.append((box, (column * cell_width + 6, row * cell_height + 6), slots))
    labelled = []
    for f, (frame, time) in enumerate(zip(frames, times)):
        image = Image.fromarray(frame)
        draw = ImageDraw.Draw(image)
        for box, (x, y), _ in boxes:
            image.paste(box, (x - 3, y - 3))
        draw.text(corner, f"t = {time:5.2f} s", fill=(255, 255, 255))
        for tile, (_, (x, y), slots) in zip(tiles, boxes[1:]):
            for error, (left, top, colour) in zip(tile.errors[f], slots):
                draw.text((x + left, y + top), _error_text(error), fill=colour)
        labelled.append(np.asarray(image))
    return labelled


_WIDEST_ERROR = "000.0 cm"  # the room an error's text gets (:func:`_error_text`)


def _error_text(error: float) -> str:
    if not np.isfinite(error):
        return "stopped"
    return f"{error * 100:.1f} cm" if error < 10 else f"{error:.0f} m"


def _box(measure, heading: str, rows, *, draw_heading: bool, draw_entries: bool):
    """A dark box (a PIL image) for ``heading`` and below it ``rows`` of (text, rgba) entries, each
    after its colour key, and (left, top, colour) of each entry's text from the box's inner corner.
    A text not drawn is a template of the room it gets: the caller draws it on each frame."""
    from PIL import Image, ImageDraw

    places, right = [], measure.textlength(heading)
    for n, row in enumerate(rows, start=1):
        left = 0.0
        for text, rgba in row:
            places.append((left, _LINE * n, text, tuple(int(255 * c) for c in rgba[:3])))
            left += 14 + measure.textlength(text) + 8
            right = max(right, left - 8)
    box = Image.new("RGB", (int(right) + 7, _LINE * (len(rows) + 1) + 4), (0, 0, 0))
    draw = ImageDraw.Draw(box)
    if draw_heading:
        draw.text((3, 3), heading, fill=(255, 255, 255))
    slots = []
    for left, top, text, colour in places:
        draw.rectangle([left + 3, top + 6, left + 12, top + 14], fill=colour)
        if draw_entries:
            draw.text((left + 17, top + 3), text, fill=colour)
        slots.append((int(left) + 14, top, colour))
    return box, slots


def write_video(path: pathlib.Path, frames: list[np.ndarray], *, fps: float) -> pathlib.Path:
    """Write ``frames`` (each (height, width, 3) uint8) to ``path`` at ``fps`` frames per second."""
    import imageio_ffmpeg
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    # qp 20 is mediapy's own default at this size; x264's "veryfast" preset encodes in under half
    # the time of its default at about the same file size (measured on a circle video: 2.4 s, 5.3 s)
    mediapy.write_video(str(path), frames, fps=fps, qp=20, ffmpeg_args=["-preset", "veryfast"])
    return path


@dataclasses.dataclass(frozen=True)
class VideoRequest:
    """Everything a worker process needs to render and write a video: plain data, no MuJoCo objects."""

    model: str  # the robot's MJCF file or shipped name, as the configuration gives it
    wheels: tuple[str, str]
    settings: object  # ddmr_mj.mj.settings.ModelSettings
    tiles: list[VideoTile]
    legend: list[tuple[str, tuple[float, ...]]]
    times: np.ndarray  # (frames,) simulated time of each frame [s]
    reference_xy: np.ndarray  # (N, 2) the reference path [m]
    size: tuple[int, int]  # width, height [px] of the whole frame
    fps: float
    path: pathlib.Path


def prepare_worker() -> None:
    """Import what :func:`render_video` needs (about 2 s), in a worker started before its frames
    are ready: the parent's first runs leave a core free for it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops this process when it is stopped
    import imageio_ffmpeg  # noqa: F401
    import mediapy  # noqa: F401
    from PIL import Image  # noqa: F401

    from ddmr_mj.mj import loading, render  # noqa: F401


def render_video(request: VideoRequest, part: int = 0, parts: int = 1) -> pathlib.Path:
    """Render, label and write part ``part`` of ``parts`` of ``request``'s video (consecutive
    frames; the whole video where ``parts`` is 1) to its own file (:func:`part_path`), or the whole
    to ``request.path``; in a worker process: its parent handles Ctrl-C."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops this process when it is stopped
    from ddmr_mj.mj.loading import load_robot
    from ddmr_mj.mj.render import render_tiles

    robot = load_robot(request.model, wheels=request.wheels, settings=request.settings)
    width, height = request.size
    total = len(request.times)
    begin, end = part * total // parts, (part + 1) * total // parts
    actors = [tile.actors for tile in request.tiles]
    images = render_tiles(
        robot, actors, reference_xy=request.reference_xy, width=width, height=height, frames=range(begin, end)
    )
    tiles = [dataclasses.replace(tile, errors=tile.errors[begin:end]) for tile in request.tiles]
    labelled = label_frames(images, request.times[begin:end], request.legend, tiles)
    return write_video(part_path(request.path, part) if parts > 1 else request.path, labelled, fps=request.fps)


def video_parts(request: VideoRequest) -> int:
    """How many parts :func:`render_video` renders ``request`` in: :data:`VIDEO_PARTS`, or one per frame if fewer."""
    return max(1, min(VIDEO_PARTS, len(request.times)))


def part_path(path: pathlib.Path, part: int) -> pathlib.Path:
    """The file part ``part`` of the video ``path`` is written to, beside it."""
    return path.with_name(f"{path.stem}.part{part}{path.suffix}")


def join_video(path: pathlib.Path, parts: int) -> pathlib.Path:
    """The ``parts`` files of the video ``path`` (:func:`part_path`, from one encoder's settings)
    joined into ``path`` by ffmpeg's concat demuxer, the streams copied, not encoded again; the parts removed."""
    import subprocess

    import imageio_ffmpeg

    if parts == 1:
        return path
    files = [part_path(path, part) for part in range(parts)]
    listing = path.with_name(f"{path.stem}.parts.txt")
    listing.write_text("".join(f"file '{file.name}'\n" for file in files))
    try:
        command = [imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-y", "-f", "concat", "-safe", "0"]
        done = subprocess.run(command + ["-i", str(listing), "-c", "copy", str(path)], capture_output=True, text=True)
        if done.returncode != 0:
            raise DdmrError(f"ffmpeg could not join the video's parts: {' '.join(done.stderr.split())[:300]}")
    finally:
        for file in (listing, *files):
            file.unlink(missing_ok=True)
    return path
