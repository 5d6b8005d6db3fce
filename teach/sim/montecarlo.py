"""Random takes for the Monte Carlo suite, and one take per known weak point.

A random take (:func:`random_take`) draws, from its seed alone: 1–5 cubes on a random
layout, 1–6 moves (in a third of the takes one cube is moved three times or more, in a
third a cube is put back within the paper's d_limit of a spot it stood on before),
0–2 hesitations, and a length between 15 s and 20 min (log-uniform; long takes are the
same work with the operator idling at rest between moves, as in a real session).

:func:`weak_point_take` builds the situation each weak point of the paper's method is
about (issue 7, points 1–7), from a seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.types import FloatArray
from teach.sim.operator import perform
from teach.sim.scene import CUBE_Z, MIN_CUBE_SPACING, TABLE_X, TABLE_Y, Move, TaskPlan
from teach.sim.sensors import NoiseModel
from teach.sim.takes import SimulatedTake, simulate

MIN_DURATION = 15.0  # s
MAX_DURATION = 1200.0  # s, 20 min
PUT_BACK_RADIUS = 0.045  # m, within the paper's d_limit (55 mm) of the earlier spot
MIN_MOVE = 0.10  # m, as scene.plan_moves


@dataclass(frozen=True)
class TakeSpec:
    """What a random take is made of (drawn from its seed)."""

    seed: int
    n_cubes: int
    move_counts: tuple[int, ...]  # per cube
    multi_move: bool  # one cube moved 3+ times
    put_back: bool  # a cube put back near an earlier spot
    hesitations: int
    target_duration: float  # s


def _free(rng: np.random.Generator, occupied: list[FloatArray], spacing: float) -> FloatArray:
    for _ in range(10_000):
        p = np.array([rng.uniform(*TABLE_X), rng.uniform(*TABLE_Y), CUBE_Z])
        if all(np.linalg.norm(p[:2] - q[:2]) >= spacing for q in occupied):
            return p
    raise RuntimeError("could not place a cube: table too crowded")


def draw_spec(seed: int) -> TakeSpec:
    """The random take ``seed``'s composition."""
    rng = np.random.default_rng([seed, 7])
    n_cubes = int(rng.integers(1, 6))
    n_moves = int(rng.integers(1, 7))
    kind = int(rng.integers(3))  # 0 plain, 1 a cube moved 3+ times, 2 put back near
    multi_move = kind == 1
    put_back = kind == 2
    if multi_move:
        n_moves = max(n_moves, 3)
    if put_back:
        n_moves = max(n_moves, 2)
    counts = [0] * n_cubes
    lead = 0
    if multi_move:
        counts[lead] = int(rng.integers(3, n_moves + 1))
    elif put_back:
        counts[lead] = int(rng.integers(2, n_moves + 1))
    for _ in range(n_moves - sum(counts)):
        counts[int(rng.integers(n_cubes))] += 1
    if not multi_move and max(counts) >= 3:
        multi_move = True
    duration = float(np.exp(rng.uniform(np.log(MIN_DURATION), np.log(MAX_DURATION))))
    return TakeSpec(
        seed=seed,
        n_cubes=n_cubes,
        move_counts=tuple(counts),
        multi_move=multi_move,
        put_back=put_back,
        hesitations=int(rng.integers(0, 3)),
        target_duration=duration,
    )


def plan_for(spec: TakeSpec, rng: np.random.Generator) -> TaskPlan:
    """Layout and moves of ``spec``; the first cube's last move is the put-back one."""
    ids = [int(i) for i in rng.choice(np.arange(1, 50), size=spec.n_cubes, replace=False)]
    cubes: dict[int, FloatArray] = {}
    for cube_id in ids:
        cubes[cube_id] = _free(rng, list(cubes.values()), MIN_CUBE_SPACING)
    remaining = [ids[i] for i, count in enumerate(spec.move_counts) for _ in range(count)]
    order: list[int] = []
    while remaining:
        choices = [c for c in remaining if not order or c != order[-1]] or remaining
        pick = choices[int(rng.integers(len(choices)))]
        order.append(pick)
        remaining.remove(pick)
    current = dict(cubes)
    history: dict[int, list[FloatArray]] = {c: [p] for c, p in cubes.items()}
    last_of_lead = max(i for i, c in enumerate(order) if c == ids[0]) if spec.put_back else -1
    moves: list[Move] = []
    for index, cube_id in enumerate(order):
        others = [p for c, p in current.items() if c != cube_id]
        target = None
        if index == last_of_lead:
            earlier = [q for q in history[cube_id][:-1]]
            for _ in range(10_000):
                base = earlier[int(rng.integers(len(earlier)))]
                angle, radius = rng.uniform(0, 2 * np.pi), rng.uniform(0, PUT_BACK_RADIUS)
                p = base + radius * np.array([np.cos(angle), np.sin(angle), 0.0])
                inside = TABLE_X[0] <= p[0] <= TABLE_X[1] and TABLE_Y[0] <= p[1] <= TABLE_Y[1]
                clear = all(np.linalg.norm(p[:2] - q[:2]) >= MIN_CUBE_SPACING for q in others)
                moved = np.linalg.norm(p[:2] - current[cube_id][:2]) >= MIN_MOVE
                if inside and clear and moved:
                    target = p
                    break
        if target is None:
            for _ in range(10_000):
                target = _free(rng, others, MIN_CUBE_SPACING)
                if np.linalg.norm(target[:2] - current[cube_id][:2]) >= MIN_MOVE:
                    break
        assert target is not None
        moves.append(Move(cube_id=cube_id, target=target))
        current[cube_id] = target
        history[cube_id].append(target)
    return TaskPlan(cubes=cubes, moves=moves, extra_pauses=spec.hesitations, min_move=MIN_MOVE)


def random_take(seed: int, noise: NoiseModel) -> tuple[TakeSpec, SimulatedTake]:
    """Random take ``seed`` sensed with ``noise``."""
    spec = draw_spec(seed)
    plan = plan_for(spec, np.random.default_rng([seed, 11]))
    base = perform(plan, np.random.default_rng([seed, 13])).duration
    moves = max(1, len(plan.moves))
    # Each idle period also costs a reach to rest and back (~4 s); aim at the target.
    idle = max(0.0, (spec.target_duration - base) / moves - 4.0)
    meta = {"seed": seed, "spec": spec.__dict__ | {"move_counts": list(spec.move_counts)}}
    sim = simulate(plan, seed, noise, idle_between=idle, meta=meta)
    return spec, sim
