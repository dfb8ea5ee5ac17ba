"""How fast each way of stepping the robot runs, as ratios taken in one run on this machine.

    python -m experiments.bench [--out runs] [--no-sweep] [--scorecard]

Prints, and writes to bench.json in its run folder, one JSON object on its last line:
raw_step_us (a plain mj_step loop), rollout_step_us (open-loop mujoco.rollout, all cores, per
robot-step), closed_loop_step_us (one closed-loop MuJoCo run with the cascade and full traces, per
step), feasible_step_us (the same with the feasible GFTSMC cascade under the motor limit, less its
planned join) and feasible_join_ms (that join, once a run), row_controller_step_us and
stepwise_controller_step_us (a controller of yours, Kanayama's law as a ddmr_mj.RowController, on
the compiled loop and called a step at a time), batch_step_us (the closed-loop MuJoCo
batch of 256 on mujoco.rollout, all cores, per robot-step), analytic_step_us (the analytic plant,
batch of 1024, per robot-step), the ratios closed_loop_over_raw, feasible_over_raw,
batch_over_rollout and stepwise_over_row_controller, sweep_runs_per_s (a 200-run sweep of 10 s runs, end to end), and
sweep_over_rollout_paper / sweep_over_rollout_feasible (each cascade's 1000-run MuJoCo sweep, 10^7
robot-steps, end to end, over open-loop rollout of as many robot-steps at rest), sweep_over_replay_*
(the same sweep over open-loop rollout of its own robot-steps: 64 of its runs replayed from their
recorded torques) and sweep_physics_over_rollout_* (the second floor over the first; 3 interleaved
rounds: about 7 of the bench's 9 minutes), and circle_end_to_end_s
(python -m experiments.circle --renderer egl in a process of its own, video included); with
--scorecard, scorecard_quick_s and scorecard_full_s (python -m experiments.scorecard --quick and
the full scorecard v1, each in a process of its own: the card's budgets are about 3 and 30
minutes). Not a test: the figures depend on the machine; the ratios less so.
"""

from __future__ import annotations

import json
import sys

from ddmr_mj.app.registry import EXPERIMENTS
from ddmr_mj.cli import ArgumentParser, run_main, select_renderer

EXPERIMENT = EXPERIMENTS["bench"]


def main(argv=None) -> None:
    parser = ArgumentParser(prog=EXPERIMENT.command, description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="runs", help="folder that receives the new run folder (default: runs)")
    parser.add_argument(
        "--no-sweep", action="store_true", help="skip the end-to-end figures (the sweeps and the circle experiment)"
    )
    parser.add_argument(
        "--scorecard",
        action="store_true",
        help="also time python -m experiments.scorecard --quick and the full card, each in a process of its own",
    )
    args = parser.parse_args(argv)
    select_renderer("none")
    from ddmr_mj.app.bench import run_bench_experiment

    folder, result = run_bench_experiment(
        EXPERIMENT.config_class(), out=args.out, sweep=not args.no_sweep, scorecard=args.scorecard
    )
    print(f"run folder: {folder}")
    print(json.dumps(result))


if __name__ == "__main__":
    sys.exit(run_main(main))
