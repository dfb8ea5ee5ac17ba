"""MP4 files from rendered frames: a legend and the simulated time drawn on, written by mediapy.

mediapy needs an ffmpeg binary; the imageio-ffmpeg wheel ships one, so no system package is
needed. The text is drawn with Pillow (a dependency of matplotlib) in its built-in font.
"""

from __future__ import annotations

import pathlib

import numpy as np


def label_frames(
    frames: list[np.ndarray], times: np.ndarray, legend: list[tuple[str, tuple[float, ...]]]
) -> list[np.ndarray]:
    """Each frame with ``t = ... s`` at the top left and ``legend`` (text, rgba) below it."""
    from PIL import Image, ImageDraw

    labelled = []
    for frame, time in zip(frames, times):
        image = Image.fromarray(frame)
        draw = ImageDraw.Draw(image)
        lines = [(f"t = {time:5.2f} s", (1.0, 1.0, 1.0, 1.0))] + list(legend)
        width = max(draw.textlength(text) for text, _ in lines) + 30
        draw.rectangle([4, 4, 4 + width, 8 + 14 * len(lines)], fill=(0, 0, 0))
        for row, (text, rgba) in enumerate(lines):
            colour = tuple(int(255 * c) for c in rgba[:3])
            y = 7 + 14 * row
            if row:
                draw.rectangle([9, y + 2, 19, y + 10], fill=colour)
            draw.text((24 if row else 9, y), text, fill=colour if not row else (255, 255, 255))
        labelled.append(np.asarray(image))
    return labelled


def write_video(path: pathlib.Path, frames: list[np.ndarray], *, fps: float) -> pathlib.Path:
    """Write ``frames`` (each (height, width, 3) uint8) to ``path`` at ``fps`` frames per second."""
    import imageio_ffmpeg
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    mediapy.write_video(str(path), frames, fps=fps)
    return path
