"""Drive the Sawyer backend from a separate process (for the tests that kill or interrupt it).

Usage: ``python tests/robot/sawyer_drive.py TRAJECTORY.npz MASTER_URI``. Loads a
:class:`~robot.trajectory.RobotTrajectory` saved by :func:`save_trajectory`, connects the
real ``sawyer`` backend to ``MASTER_URI`` and executes it. Exit 0 when it ran to the end,
2 with the one-line reason when the driver aborted.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from robot.base import make_robot
from robot.config_robot import RobotConfig
from robot.config_sawyer import SawyerConfig, SawyerNetworkConfig
from robot.errors import RobotError
from robot.trajectory import PoiMark, RobotTrajectory


def save_trajectory(path: Path, trajectory: RobotTrajectory) -> None:
    """Write ``trajectory`` (with its POI marks) to an ``.npz`` file."""
    marks = [
        {"sample": m.sample, "label": m.label, "action": m.action, "position": m.position.tolist()}
        for m in trajectory.pois
    ]
    np.savez(
        path,
        t=trajectory.t,
        q=trajectory.q,
        qd=trajectory.qd,
        qdd=trajectory.qdd,
        tip=trajectory.tip,
        gripper=trajectory.gripper,
        rate=trajectory.rate,
        pois=json.dumps(marks),
    )


def load_trajectory(path: Path) -> RobotTrajectory:
    """Read a trajectory written by :func:`save_trajectory`."""
    with np.load(path) as data:
        marks = tuple(
            PoiMark(m["sample"], m["label"], m["action"], np.asarray(m["position"]))
            for m in json.loads(str(data["pois"]))
        )
        return RobotTrajectory(
            t=data["t"],
            q=data["q"],
            qd=data["qd"],
            qdd=data["qdd"],
            tip=data["tip"],
            gripper=data["gripper"],
            pois=marks,
            rate=float(data["rate"]),
        )


def main(argv: list[str]) -> int:
    trajectory = load_trajectory(Path(argv[0]))
    sawyer = SawyerConfig(network=SawyerNetworkConfig(master_uri=argv[1], ros_ip="127.0.0.1"))
    robot = make_robot("sawyer", RobotConfig(), sawyer=sawyer, out=lambda s: print(s, flush=True))
    try:
        with robot:
            report = robot.execute(trajectory)
    except RobotError as err:
        print(f"error: {err}", flush=True)
        return 2
    print(f"done: {report.samples} samples", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
