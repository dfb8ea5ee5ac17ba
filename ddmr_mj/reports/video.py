"""MP4 files from rendered frames: a legend and the simulated time drawn on, written by mediapy.

mediapy needs an ffmpeg binary; the imageio-ffmpeg wheel ships one, so no system package is
needed. The text is drawn with Pillow (a dependency of matplotlib) in its built-in font.
"""

from __future__ import annotations

import dataclasses
import pathlib
import signal

import numpy as np


def label_frames(
    frames: list[np.ndarray], times: np.ndarray, legend: list[tuple[str, tuple[float, ...]]]
) -> list[np.ndarray]:
    """Each frame with ``t = ... s`` at the top left and ``legend`` (text, rgba) below it.

    The legend box is drawn once and pasted onto every frame; only the time is drawn per frame.
    """
    from PIL import Image, ImageDraw

    if not frames:
        return []
    first = Image.fromarray(frames[0])
    measure = ImageDraw.Draw(first)
    lines = [(f"t = {max(times, default=0.0):5.2f} s", (1.0, 1.0, 1.0, 1.0))] + list(legend)
    width = int(max(measure.textlength(text) for text, _ in lines) + 30)
    box = Image.new("RGB", (width + 1, 5 + 14 * len(lines)), (0, 0, 0))
    draw = ImageDraw.Draw(box)
    for row, (text, rgba) in enumerate(lines[1:], start=1):
        colour = tuple(int(255 * c) for c in rgba[:3])
        y = 3 + 14 * row
        draw.rectangle([5, y + 2, 15, y + 10], fill=colour)
        draw.text((20, y), text, fill=colour)
    labelled = []
    for frame, time in zip(frames, times):
        image = Image.fromarray(frame)
        image.paste(box, (4, 4))
        ImageDraw.Draw(image).text((9, 7), f"t = {time:5.2f} s", fill=(255, 255, 255))
        labelled.append(np.asarray(image))
    return labelled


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
    actors: list  # ddmr_mj.mj.render.Actor, each with its qpos per frame
    legend: list[tuple[str, tuple[float, ...]]]
    times: np.ndarray  # (frames,) simulated time of each frame [s]
    reference_xy: np.ndarray  # (N, 2) the reference path [m]
    size: tuple[int, int]  # width, height [px]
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


def render_video(request: VideoRequest) -> pathlib.Path:
    """Render, label and write ``request``'s video (in a worker process: its parent handles Ctrl-C)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops this process when it is stopped
    from ddmr_mj.mj.loading import load_robot
    from ddmr_mj.mj.render import render_frames

    robot = load_robot(request.model, wheels=request.wheels, settings=request.settings)
    width, height = request.size
    frames = render_frames(robot, request.actors, reference_xy=request.reference_xy, width=width, height=height)
    return write_video(request.path, label_frames(frames, request.times, request.legend), fps=request.fps)
