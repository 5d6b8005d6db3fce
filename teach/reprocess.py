"""Recompute a take from its raw streams with the current config; rewrite its ``.rrd``.

``raw/imu.csv`` → inertial tool-tip estimate (:func:`pipeline.inertial.estimate`, the
``[inertial]`` config) → ``hand.csv`` (take time ≥ 0, before ``take.json``'s
``recording_stop``); ``raw/objects.csv`` → ``objects.csv``; ``raw/trigger.csv`` →
``trigger.csv`` (the pinch changes inside the same window); then ``teach correct`` and the
rerun view. A take cut short by a crash is processed as far as its raw streams go.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pipeline.inertial import InertialParams, estimate
from pipeline.types import HandTrajectory, ObjectObservations, TriggerSignal
from teach import rerun_log, session
from teach import take as take_io
from teach.cli import main
from teach.config import load_config
from teach.errors import TakeError


def rebuild_take_files(folder: Path, params: InertialParams) -> dict[str, int]:
    """Write hand.csv, objects.csv, trigger.csv from ``raw/``; return rows of each."""
    meta = session.read_take_json(folder)
    signals = session.read_raw_imu(folder)
    calibration_start = meta.get("calibration_start")
    try:
        result = estimate(
            signals,
            params,
            calibration_start=None if calibration_start is None else float(calibration_start),
        )
    except ValueError as err:
        raise TakeError(folder / session.IMU_FILE, f"inertial estimate: {err}") from None
    # The recording window the operator marked (take.json), else everything from 0.
    stop = float(meta.get("recording_stop", np.inf))
    keep = (result.t >= 0.0) & (result.t < stop)
    hand = HandTrajectory(t=result.t[keep], p=result.tip[keep])
    if hand.t.size < 2:
        raise TakeError(folder / session.IMU_FILE, "no IMU samples after the take's start")
    objects = session.read_raw_numeric(folder, session.OBJECTS_FILE, session.OBJECT_COLUMNS)
    objects = objects[objects[:, 0] < stop]
    if objects.shape[0] == 0:
        raise TakeError(folder / session.OBJECTS_FILE, "no camera detections")
    trigger = session.read_raw_numeric(folder, session.TRIGGER_FILE, session.TRIGGER_COLUMNS)
    # The pinch: changes inside the window (the double presses around it are controls).
    trigger = trigger[(trigger[:, 0] >= 0.0) & (trigger[:, 0] < stop)]
    if trigger.shape[0] == 0 or trigger[0, 0] != 0.0:
        trigger = np.vstack([[0.0, 0.0], trigger])  # released at the start (DESIGN.md)
    take_io.write_hand(folder, hand)
    take_io.write_objects(
        folder,
        ObjectObservations(t=objects[:, 0], ids=objects[:, 1].astype(np.int64), p=objects[:, 2:5]),
    )
    take_io.write_trigger(
        folder, TriggerSignal(t=trigger[:, 0], pressed=trigger[:, 1].astype(bool))
    )
    return {"imu": sum(s.t.size for s in signals.values()), "hand": hand.t.size,
            "objects": objects.shape[0], "trigger": trigger.shape[0]}  # fmt: skip


def reprocess(
    folder: Path, *, config: str | None = None, overrides: Sequence[str] = ()
) -> dict[str, int]:
    """Raw streams → take files → ``teach correct`` → ``recording.rrd``."""
    if not (folder / session.RAW).is_dir():
        raise TakeError(folder / session.RAW, "no raw streams to reprocess")
    params: InertialParams = load_config(config, overrides).section("inertial")
    counts = rebuild_take_files(folder, params)
    config_args = [*(["--config", config] if config else []),
                   *[a for o in overrides for a in ("--set", o)]]  # fmt: skip
    if main(["correct", str(folder), *config_args]) != 0:
        raise TakeError(folder, "the correction failed")
    rerun_log.write_take_recording(folder)
    return counts
