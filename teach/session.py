"""The recording session: a state machine around the sensors, and crash-safe raw streams.

States (each transition is appended to ``raw/session.jsonl`` and shown live)::

    connect → health_check → calibration → armed → recording → correcting → review
            → replay → done                      (any state → done on Ctrl-C, data kept)

The raw streams are the record of a take (the ``.rrd`` is a view regenerated from them):
CSV files under ``raw/``, appended as samples arrive and flushed at least every
``flush_interval`` (1 s), so a killed process loses at most the last second. A reader
drops a last line cut short by a kill (:func:`read_raw_csv`).

=================  =========================================  ======================
file               columns                                    stream
=================  =========================================  ======================
``raw/imu.csv``    ``t,segment,ax,ay,az,gx,gy,gz`` (sensor    MTw accelerometer and
                   frame, m/s², rad/s)                        gyroscope, per segment
``raw/objects.csv`` ``t,id,x,y,z`` (cube centre, base frame)  camera marker detections
``raw/trigger.csv`` ``t,pressed`` (one row per change)        trigger
``raw/session.jsonl`` ``{"t", "state"|"text", "wall"}``       session events
=================  =========================================  ======================

Times are seconds of take time (0 = start of the demonstration; the IMUs' still
calibration pose comes before 0).
"""

from __future__ import annotations

import csv
import enum
import json
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from pipeline.inertial import SEGMENTS, InertialParams, SegmentSignals
from pipeline.types import FloatArray
from teach.errors import TakeError, TeachError

RAW = "raw"
IMU_FILE = "raw/imu.csv"
OBJECTS_FILE = "raw/objects.csv"
TRIGGER_FILE = "raw/trigger.csv"
SESSION_FILE = "raw/session.jsonl"
TAKE_JSON = "take.json"

IMU_COLUMNS = ("t", "segment", "ax", "ay", "az", "gx", "gy", "gz")
OBJECT_COLUMNS = ("t", "id", "x", "y", "z")
TRIGGER_COLUMNS = ("t", "pressed")
FLUSH_INTERVAL = 1.0  # s (wall clock): the most a killed recorder may lose


class State(enum.Enum):
    """Session states, in order."""

    CONNECT = "connect"
    HEALTH_CHECK = "health_check"
    CALIBRATION = "calibration"
    ARMED = "armed"
    RECORDING = "recording"
    CORRECTING = "correcting"
    REVIEW = "review"
    REPLAY = "replay"
    DONE = "done"


# Allowed transitions (DONE is reachable from everywhere: Ctrl-C, discard, failure).
TRANSITIONS: dict[State, frozenset[State]] = {
    State.CONNECT: frozenset({State.HEALTH_CHECK}),
    State.HEALTH_CHECK: frozenset({State.CALIBRATION}),
    State.CALIBRATION: frozenset({State.ARMED}),
    State.ARMED: frozenset({State.RECORDING}),
    State.RECORDING: frozenset({State.CORRECTING, State.ARMED}),  # ARMED: redo
    State.CORRECTING: frozenset({State.REVIEW}),
    State.REVIEW: frozenset({State.REPLAY, State.ARMED}),
    State.REPLAY: frozenset(),
    State.DONE: frozenset(),
}


class StateMachine:
    """The current state; every transition checked and appended to ``raw/session.jsonl``."""

    def __init__(self, folder: Path, clock: Any = time.monotonic) -> None:
        self.state = State.CONNECT
        self.path = folder / SESSION_FILE
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.clock = clock
        self.start = clock()
        self.history: list[tuple[float, State]] = [(0.0, self.state)]
        self._write({"state": self.state.value})

    @property
    def elapsed(self) -> float:
        """Seconds since the session started."""
        return float(self.clock() - self.start)

    def _write(self, entry: dict[str, Any]) -> None:
        entry = {"t": round(self.elapsed, 4), "wall": time.time(), **entry}
        with self.path.open("a") as handle:
            handle.write(json.dumps(entry) + "\n")

    def go(self, state: State, note: str = "", *, take_t: float | None = None) -> None:
        """Move to ``state`` (TeachError if the transition is not allowed).

        ``take_t`` is the take time of the transition when it happens during the stream
        (the rerun view puts the entry there; otherwise at the session's elapsed time).
        """
        if state is not State.DONE and state not in TRANSITIONS[self.state]:
            raise TeachError(f"session: no transition {self.state.value} → {state.value}")
        self.state = state
        self.history.append((self.elapsed, state))
        entry: dict[str, Any] = {"state": state.value}
        if note:
            entry["text"] = note
        if take_t is not None:
            entry["take_t"] = round(take_t, 4)
        self._write(entry)

    def note(self, text: str, *, take_t: float | None = None) -> None:
        """A message in the current state."""
        entry: dict[str, Any] = {"state": self.state.value, "text": text}
        if take_t is not None:
            entry["take_t"] = round(take_t, 4)
        self._write(entry)


# ------------------------------------------------------------------------------ raw streams
class RawWriter:
    """Append rows to one CSV stream; flush to the OS at least every ``interval`` seconds."""

    def __init__(self, path: Path, columns: Sequence[str], interval: float = FLUSH_INTERVAL):
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._handle: IO[str] = path.open("a", newline="")
        self._writer = csv.writer(self._handle, lineterminator="\n")
        self._writer.writerow(columns)
        self._handle.flush()
        self.interval = interval
        self._last_flush = time.monotonic()
        self.rows = 0

    def write(self, row: Sequence[Any]) -> None:
        """Append one row (flushed within ``interval``)."""
        self._writer.writerow(row)
        self.rows += 1
        self.tick()

    def tick(self) -> None:
        """Flush if the last flush is ``interval`` old (call this even when idle)."""
        now = time.monotonic()
        if now - self._last_flush >= self.interval:
            self._handle.flush()
            self._last_flush = now

    def close(self) -> None:
        """Flush and close."""
        if not self._handle.closed:
            self._handle.flush()
            self._handle.close()


def read_raw_csv(path: Path, columns: Sequence[str]) -> list[list[str]]:
    """Rows of a raw stream; a last line cut short by a kill (no newline, or short) dropped."""
    if not path.is_file():
        raise TakeError(path, "file not found")
    text = path.read_text()
    lines = text.split("\n")
    if lines and lines[-1] != "":
        lines = lines[:-1]  # the line being written when the recorder died
    rows = list(csv.reader(line for line in lines if line))
    if not rows or tuple(rows[0]) != tuple(columns):
        raise TakeError(path, f"header must be {','.join(columns)}", row=1)
    return [r for r in rows[1:] if len(r) == len(columns)]


def read_raw_imu(folder: Path) -> dict[str, SegmentSignals]:
    """``raw/imu.csv`` → one :class:`SegmentSignals` per segment."""
    path = folder / IMU_FILE
    rows = read_raw_csv(path, IMU_COLUMNS)
    out: dict[str, SegmentSignals] = {}
    for segment in SEGMENTS:
        values = np.array([[r[0], *r[2:]] for r in rows if r[1] == segment], dtype=np.float64)
        if values.shape[0] < 2:
            raise TakeError(path, f"fewer than 2 samples of segment {segment}")
        out[segment] = SegmentSignals(t=values[:, 0], acc=values[:, 1:4], gyr=values[:, 4:7])
    return out


def read_raw_numeric(folder: Path, name: str, columns: Sequence[str]) -> FloatArray:
    """A numeric raw stream as an (N, len(columns)) array."""
    rows = read_raw_csv(folder / name, columns)
    return np.array(rows, dtype=np.float64).reshape(-1, len(columns))


# ------------------------------------------------------------------------------ sources
@dataclass(frozen=True)
class Sample:
    """One sample of one stream at take time ``t``."""

    t: float
    stream: str  # "imu" | "objects" | "trigger"
    row: tuple[Any, ...]


@dataclass
class StreamHealth:
    """What a stream delivered so far."""

    name: str
    nominal_rate: float  # Hz (0: event stream)
    received: int = 0
    dropped: int = 0
    last_t: float = field(default=float("nan"))


@dataclass(frozen=True)
class SimulatedCell:
    """The scripted operator's take as time-ordered sensor samples (the cell's twin).

    The IMU samples are the simulated MTw signals (accelerometer, gyroscope) of the arm
    performing the demonstration, the camera samples the cube detections, the trigger
    the pinch changes — the same model as :mod:`teach.sim`.
    """

    samples: tuple[Sample, ...]
    calibration_start: float
    duration: float
    meta: dict[str, Any]

    @classmethod
    def table_task(cls, task: int, seed: int, noise: str = "paper") -> SimulatedCell:
        """Table I task ``task`` (layout and noise from ``seed``)."""
        from teach.sim.arm import ArmModel, simulate_arm
        from teach.sim.imu_model import ImuErrorModel, mtw_signals
        from teach.sim.takes import simulate_table_task

        sim = simulate_table_task(task, seed, noise)
        rng = np.random.default_rng([seed, task, 7])
        params = InertialParams()
        motion = simulate_arm(sim.demo, params, ArmModel(), rng)
        signals = mtw_signals(motion, params, ImuErrorModel(), rng)
        samples: list[Sample] = []
        for segment in SEGMENTS:
            s = signals[segment]
            for k, tk in enumerate(motion.t):
                samples.append(
                    Sample(float(tk), "imu", (round(float(tk), 4), segment, *s.acc[k], *s.gyr[k]))
                )
        objects = sim.objects
        for k in range(objects.t.size):
            samples.append(
                Sample(
                    float(objects.t[k]),
                    "objects",
                    (float(objects.t[k]), int(objects.ids[k]), *objects.p[k]),
                )
            )
        trigger = sim.trigger
        for k in range(trigger.t.size):
            samples.append(
                Sample(
                    float(trigger.t[k]), "trigger", (float(trigger.t[k]), int(trigger.pressed[k]))
                )
            )
        samples.sort(key=lambda s: s.t)
        meta = {"task": task, "seed": seed, "noise": noise, "sensors": "simulated cell"}
        return cls(tuple(samples), float(motion.calibration_start), float(sim.demo.duration), meta)

    def stream(self, speed: float = 1.0) -> Iterator[Sample]:
        """The samples paced in real time (``speed`` × faster)."""
        start = time.monotonic()
        t0 = self.samples[0].t
        for sample in self.samples:
            delay = start + (sample.t - t0) / speed - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            yield sample


# ------------------------------------------------------------------------------ recorder
class Recorder:
    """Writes every sample into its raw stream and keeps per-stream health."""

    def __init__(self, folder: Path, interval: float = FLUSH_INTERVAL) -> None:
        self.writers = {
            "imu": RawWriter(folder / IMU_FILE, IMU_COLUMNS, interval),
            "objects": RawWriter(folder / OBJECTS_FILE, OBJECT_COLUMNS, interval),
            "trigger": RawWriter(folder / TRIGGER_FILE, TRIGGER_COLUMNS, interval),
        }
        self.health = {
            "imu": StreamHealth("IMU (3 MTw)", 300.0),
            "objects": StreamHealth("camera detections", 0.0),
            "trigger": StreamHealth("trigger", 0.0),
        }

    def write(self, sample: Sample) -> None:
        """Append ``sample`` to its stream."""
        self.writers[sample.stream].write(sample.row)
        health = self.health[sample.stream]
        health.received += 1
        health.last_t = sample.t
        for writer in self.writers.values():
            writer.tick()

    def close(self) -> None:
        """Flush and close every stream."""
        for writer in self.writers.values():
            writer.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_take_json(folder: Path, payload: dict[str, Any]) -> None:
    """Write (or update) ``take.json``, atomically."""
    from teach import take as take_io

    path = folder / TAKE_JSON
    current = json.loads(path.read_text()) if path.is_file() else {}
    current.update(payload)
    take_io.write_all_or_nothing({path: take_io.json_writer(current)})


def read_take_json(folder: Path) -> dict[str, Any]:
    """``take.json`` (empty if absent)."""
    path = folder / TAKE_JSON
    if not path.is_file():
        return {}
    try:
        return dict(json.loads(path.read_text()))
    except json.JSONDecodeError as err:
        raise TakeError(path, f"not valid JSON: {err.msg}", row=err.lineno) from None
