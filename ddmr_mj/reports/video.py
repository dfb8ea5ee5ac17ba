"""MP4 files from rendered frames, through mediapy and the ffmpeg binary of the imageio-ffmpeg wheel."""

from __future__ import annotations

import pathlib

import numpy as np


def write_video(path: pathlib.Path, frames: list[np.ndarray], *, fps: float) -> pathlib.Path:
    """Write ``frames`` (each (height, width, 3) uint8) to ``path`` at ``fps`` frames per second."""
    import imageio_ffmpeg
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    mediapy.write_video(str(path), frames, fps=fps)
    return path
