"""``teach simulate DIR --task N --seed S``: write a synthetic take with ground truth."""

from __future__ import annotations

import argparse
from pathlib import Path

from teach.sim.sensors import NOISE_NAMES
from teach.sim.takes import simulate_table_task, write_take

HELP = "write a simulated take (the paper's Table I tasks) with its ground truth"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``teach simulate``."""
    parser.add_argument("dir", type=Path, help="take folder to write")
    parser.add_argument("--task", type=int, default=3, choices=range(1, 11), metavar="N",
                        help="Table I task, 1–10 (default 3)")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--noise", choices=NOISE_NAMES, default="paper",
                        help="sensor error level: the paper's, or twice it")  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """Simulate and write the take."""
    sim = simulate_table_task(args.task, args.seed, args.noise)
    write_take(args.dir, sim)
    print(
        f"wrote {args.dir}: Table I task {args.task}, seed {args.seed}, {args.noise} noise, "
        f"{sim.demo.duration:.1f} s, {len(sim.demo.events)} events, "
        f"IMU mean error {sim.imu_info['mean_error_m'] * 1000:.1f} mm"
    )
    return 0
