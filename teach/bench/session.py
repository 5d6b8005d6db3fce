"""Recorder load: a 10-minute simulated recording (3 IMUs at 100 Hz, camera, trigger, rerun).

The recorder part runs unpaced (as fast as it can) over 10 minutes of samples, so its
CPU time divided by 600 s is its average load at real time; the camera's render +
ArUco detection is measured on a stretch of frames at 15 frames/s and scaled to 10
minutes (rendering is the twin's cost, not the recorder's, and is reported apart).
Dropped samples = samples produced − rows in the raw files after the run.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np
import rerun as rr
from rich.console import Console
from rich.table import Table

from teach import rerun_log
from teach.session import IMU_COLUMNS, IMU_FILE, Recorder, Sample, SimulatedCell, read_raw_csv

TITLE = "Session recorder: 10 minutes of 3 IMUs at 100 Hz, camera, trigger, rerun logging"

MINUTES = 10.0


def ten_minutes(quick: bool) -> list[Sample]:
    """Table I takes one after another (seeds 0, 1, …) up to the wanted length."""
    length = 60.0 if quick else MINUTES * 60.0
    samples: list[Sample] = []
    offset, seed = 0.0, 0
    while offset < length:
        cell = SimulatedCell.table_task(10, seed)
        t0 = cell.samples[0].t
        for s in cell.samples:
            t = offset + s.t - t0
            if t < length:
                samples.append(Sample(t, s.stream, (round(t, 4), *s.row[1:])))
        offset += cell.samples[-1].t - t0 + 0.01
        seed += 1
    samples.sort(key=lambda s: s.t)
    return samples


def record(samples: list[Sample], folder: Path) -> tuple[float, float, int]:
    """Raw streams + one rerun send per second of IMU data; (CPU s, wall s, rows written)."""
    rec = rerun_log.open_recording("bench")
    rec.save(folder / rerun_log.RECORDING_FILE)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    batch: list[Sample] = []
    next_send = 1.0
    with Recorder(folder) as recorder:
        for sample in samples:
            recorder.write(sample)
            if sample.stream == "imu":
                batch.append(sample)
            if sample.t >= next_send:
                _send(rec, batch)
                batch, next_send = [], next_send + 1.0
        _send(rec, batch)
    rec.flush()
    rec.disconnect()
    rows = len(read_raw_csv(folder / IMU_FILE, IMU_COLUMNS))
    return time.process_time() - cpu0, time.perf_counter() - wall0, rows


def _send(rec: rr.RecordingStream, batch: list[Sample]) -> None:
    for segment in ("upper_arm", "forearm", "hand"):
        rows = [s.row for s in batch if s.row[1] == segment]
        if len(rows) < 1:
            continue
        values = np.array([[r[0], *r[2:]] for r in rows], dtype=np.float64)
        rerun_log.log_imu(
            rec,
            segment,
            rerun_log.ImuSeries(t=values[:, 0], acc=values[:, 1:4], gyr=values[:, 4:7]),
        )


def camera_cost(seconds: float) -> tuple[float, float, int]:
    """CPU s per frame of (render, detect) over ``seconds`` of 15 frames/s; and frames."""
    from drivers.camera.aruco import CubeMarkerDetector
    from drivers.camera.config_camera import CameraConfig
    from drivers.camera.intrinsics import Intrinsics
    from drivers.camera.tracker import CubeTracker
    from drivers.camera.twin import CameraTwin, CubeTrack, TableRenderer
    from teach.sim.operator import perform
    from teach.sim.scene import table_task_plan

    config = CameraConfig()
    intrinsics = Intrinsics.sawyer_hand_camera()
    demo = perform(table_task_plan(3, np.random.default_rng(0)), np.random.default_rng(0))
    cubes = [CubeTrack(i, demo.t, p, yaw=0.3) for i, p in demo.cube_tracks.items()]
    renderer = TableRenderer(intrinsics, config.camera2base, config.aruco, seed=0)
    tracker = CubeTracker(CubeMarkerDetector(config.aruco, intrinsics), config.camera2base)
    render = detect = 0.0
    frames = 0
    with CameraTwin(renderer, cubes, rate=15.0, start=5.0, end=5.0 + seconds) as camera:
        iterator = iter(camera.frames())
        while True:
            c0 = time.process_time()
            frame = next(iterator, None)
            c1 = time.process_time()
            if frame is None:
                break
            tracker.process(frame)
            render += c1 - c0
            detect += time.process_time() - c1
            frames += 1
    return render / max(frames, 1), detect / max(frames, 1), frames


def run(quick: bool) -> None:
    """Print the recorder's CPU load and drops, and the camera's per-frame cost."""
    console = Console()
    samples = ten_minutes(quick)
    length = samples[-1].t
    imu = sum(1 for s in samples if s.stream == "imu")
    with tempfile.TemporaryDirectory() as tmp:
        cpu, wall, rows = record(samples, Path(tmp))
    try:
        render, detect, frames = camera_cost(4.0 if quick else 20.0)
    except Exception as err:  # the camera twin is optional for this section
        console.print(f"camera twin unavailable: {err}")
        render = detect = math.nan
        frames = 0
    table = Table(title=f"{length / 60:.1f} min recording, {imu} IMU samples")
    for name in ("part", "CPU s", "of one core at real time", "dropped"):
        table.add_column(name, justify="right" if name != "part" else "left")
    table.add_row(
        "raw CSV (IMU, detections, trigger) + rerun IMU",
        f"{cpu:.1f}",
        f"{cpu / length * 100:.1f}%",
        str(imu - rows),
    )
    table.add_row(
        f"ArUco detection, 15 frames/s ({frames} frames measured)",
        f"{detect * 15 * length:.1f}",
        f"{detect * 15 * 100:.1f}%",
        "—",
    )
    table.add_row(
        "camera twin rendering (not the recorder)",
        f"{render * 15 * length:.1f}",
        f"{render * 15 * 100:.1f}%",
        "—",
    )
    console.print(table)
    console.print(
        f"recorder (raw + rerun + detection): {(cpu / length + detect * 15) * 100:.1f}% of one "
        f"core on average (target < 50%); wall time of the unpaced recorder {wall:.1f} s"
    )
