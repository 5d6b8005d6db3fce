"""Correction benchmarks: the paper's Table I on simulated takes, and cost vs take length."""

from __future__ import annotations

import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from pipeline import correct
from pipeline.params import PipelineParams
from teach.sim.scene import TABLE_I, plan_moves
from teach.sim.score import score_events
from teach.sim.sensors import NoiseModel
from teach.sim.takes import simulate, simulate_table_task, truth_json, write_take

TITLE = "Correction: Table I on simulated takes, and cost vs take length"


def table_i(console: Console, seeds: range, mode: str) -> None:
    table = Table(
        title=f"Table I, simulated ({mode} mode, paper noise, seeds {seeds.start}–{seeds.stop - 1})"
    )
    for column in ("task", "seed", "N_H", "N_O", "N_P", "events", "median mm", "max mm",
                   "IMU only", "corrected"):  # fmt: skip
        table.add_column(column, justify="right")
    corrected_ok = raw_ok = total = 0
    for task in TABLE_I:
        for seed in seeds:
            sim = simulate_table_task(task, seed)
            result = correct(sim.hand, sim.objects, sim.trigger, PipelineParams(mode=mode))
            truth = truth_json(sim)
            score, raw = score_events(result.corrected, truth), score_events(sim.hand, truth)
            total += 1
            corrected_ok += score.success
            raw_ok += raw.success
            table.add_row(
                str(task), str(seed), str(len(result.hand_pois)), str(len(result.object_pois)),
                str(len(result.pairs)), str(len(sim.demo.events)), f"{score.median * 1000:.1f}",
                f"{score.worst * 1000:.1f}", str(int(raw.success)), str(int(score.success)),
            )  # fmt: skip
    console.print(table)
    console.print(
        f"corrected succeeds on {corrected_ok}/{total} takes; IMU only on {raw_ok}/{total}"
    )


def long_take(seconds: float, seed: int) -> Path:
    """A take of about ``seconds``: four cubes moved over and over (about one move per 8 s)."""
    rng = np.random.default_rng(seed)
    moves = max(1, int(seconds / 8.5))
    counts = [moves // 4 + (1 if i < moves % 4 else 0) for i in range(4)]
    plan = plan_moves(rng, 4, counts, extra_pauses=moves // 4, fresh_spots=False)
    sim = simulate(plan, seed, NoiseModel.paper())
    folder = Path(tempfile.mkdtemp(prefix=f"teach-bench-{int(seconds)}s-"))
    write_take(folder, sim)
    return folder


MEASURE = """
import resource, sys, time
start = time.perf_counter()
import teach.commands.correct, pipeline.paper, pipeline.robust
from teach.cli import main
imported = time.perf_counter()
code = main(["correct", sys.argv[1], "--out", sys.argv[2], "--mode", sys.argv[3]])
done = time.perf_counter()
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(done - start, done - imported, peak, code)
"""


def scaling(console: Console, lengths: tuple[float, ...], mode: str) -> None:
    table = Table(title=f"teach correct vs take length (fresh process each; {mode} mode)")
    for column in ("take s", "hand samples", "process wall s", "correct s", "peak MB", "exit"):
        table.add_column(column, justify="right")
    walls: dict[float, tuple[int, float]] = {}
    for seconds in lengths:
        folder = long_take(seconds, seed=int(seconds))
        samples = sum(1 for _ in (folder / "hand.csv").open()) - 1
        out = folder / "out"
        done = subprocess.run(
            [sys.executable, "-c", MEASURE, str(folder), str(out), mode],
            capture_output=True, text=True, check=False,
        )  # fmt: skip
        wall, work, peak_kb, code = done.stdout.strip().splitlines()[-1].split()
        walls[seconds] = (samples, float(work))
        table.add_row(f"{seconds:.0f}", str(samples), f"{float(wall):.2f}", f"{float(work):.2f}",
                      f"{int(peak_kb) / 1024:.0f}", code)  # fmt: skip
        if code != "0":
            console.print(f"[red]{seconds:.0f} s take: {done.stderr.strip()[-300:]}[/red]")
    console.print(table)
    console.print(
        "process wall = interpreter start, imports (numpy, scipy, scikit-learn) and the "
        "command; correct = reading the take, correcting, writing the results"
    )
    (n0, w0), (n1, w1) = walls[lengths[0]], walls[lengths[-1]]
    nlogn = (n1 * math.log(n1)) / (n0 * math.log(n0))
    console.print(
        f"growth {lengths[0]:.0f} s → {lengths[-1]:.0f} s: correct ×{w1 / w0:.1f} for "
        f"×{n1 / n0:.1f} samples (n log n would be ×{nlogn:.1f})"
    )


def run(quick: bool) -> None:
    console = Console()
    start = time.perf_counter()
    for mode in ("paper", "robust"):
        table_i(console, range(2) if quick else range(5), mode)
    console.print(f"[dim]Table I: {time.perf_counter() - start:.1f} s[/dim]")
    for mode in ("paper", "robust"):
        scaling(console, (60.0, 300.0) if quick else (60.0, 300.0, 1200.0), mode)
