"""The paper's experiment: cascaded GFTSMC and SMC on the analytic model and the MuJoCo robot.

    python -m experiments.circle --renderer egl

Writes a new run folder under --out with config.json, circle.mp4, report.md, report.json,
traces.npz and the paper's Figs. 4-14 beside ours. Every configuration field is a flag.
"""

from __future__ import annotations

import shlex
import sys

from ddmr_mj.app.registry import EXPERIMENTS
from ddmr_mj.cli import RENDERERS, config_from_args, config_parser, run_main, select_renderer
from ddmr_mj.core.config import TORQUE_SETTINGS

EXPERIMENT = EXPERIMENTS["circle"]


def parser():
    p = config_parser(EXPERIMENT.command, __doc__.split("\n")[0], EXPERIMENT.config_class)
    video = p.add_argument_group("video")
    video.add_argument("--renderer", default="egl", help=f"MuJoCo GL backend: {', '.join(RENDERERS)} (default: egl)")
    video.add_argument("--fps", type=float, default=25.0, help="frames per simulated second, at least 25 (default: 25)")
    video.add_argument("--width", type=int, default=640, help="width [px] (default: 640)")
    video.add_argument("--height", type=int, default=480, help="height [px] (default: 480)")
    video.add_argument(
        "--video-setting",
        choices=TORQUE_SETTINGS,
        default="motor",
        help="torque setting of the paper cascade's runs the video shows when no feasible cascade runs (default: motor)",
    )
    video.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv=None) -> None:
    args = parser().parse_args(argv)
    select_renderer(args.renderer)  # before mujoco is imported
    from ddmr_mj.app.runners import run_circle_experiment

    config = config_from_args(args, EXPERIMENT.config_class, EXPERIMENT.name)
    command = EXPERIMENT.command + " " + shlex.join(argv if argv is not None else sys.argv[1:])
    folder = run_circle_experiment(
        config,
        out=args.out,
        command=command,
        renderer=args.renderer,
        fps=args.fps,
        size=(args.width, args.height),
        video_setting=args.video_setting,
        progress=not args.no_progress,
    )
    print(f"report: {folder / 'report.md'}")


if __name__ == "__main__":
    sys.exit(run_main(main))
