"""``teach reprocess TAKE``: recompute a take from ``raw/`` with the current config."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console

from teach import rerun_log
from teach.cli import add_config_arguments
from teach.reprocess import reprocess

HELP = "recompute hand/objects/trigger, the correction and recording.rrd from a take's raw/"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``teach reprocess``."""
    parser.add_argument("take", type=Path, help="take folder with raw/")
    add_config_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Reprocess and print what was recovered."""
    console = Console()
    counts = reprocess(args.take, config=args.config, overrides=args.overrides)
    console.print(
        f"{args.take}: {counts['imu']} IMU samples → {counts['hand']} hand samples, "
        f"{counts['objects']} detections, {counts['trigger']} trigger rows; "
        f"wrote {args.take / rerun_log.RECORDING_FILE}"
    )
    return 0
