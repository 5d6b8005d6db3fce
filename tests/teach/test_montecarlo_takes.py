"""The Monte Carlo take generator: what each random take is made of."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from teach.sim.montecarlo import (
    MAX_DURATION,
    MIN_DURATION,
    PUT_BACK_RADIUS,
    draw_spec,
    plan_for,
    random_take,
    trim,
    weak_point_take,
)
from teach.sim.scene import MIN_CUBE_SPACING
from teach.sim.sensors import NoiseModel


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 10_000))
def test_specs_and_plans_stay_within_the_suite(seed):
    spec = draw_spec(seed)
    assert 1 <= spec.n_cubes <= 5
    assert 1 <= sum(spec.move_counts) <= 6
    assert MIN_DURATION <= spec.target_duration <= MAX_DURATION
    assert spec.multi_move == (max(spec.move_counts) >= 3)
    plan = plan_for(spec, np.random.default_rng(seed))
    assert len(plan.moves) == sum(spec.move_counts)
    current = dict(plan.cubes)
    history = {k: [v] for k, v in plan.cubes.items()}
    for move in plan.moves:
        others = [p for c, p in current.items() if c != move.cube_id]
        assert all(
            np.linalg.norm(move.target[:2] - q[:2]) >= MIN_CUBE_SPACING - 1e-9 for q in others
        )
        history[move.cube_id].append(move.target)
        current[move.cube_id] = move.target
    if spec.put_back:
        lead = next(iter(plan.cubes))
        spots = history[lead]
        last = spots[-1]
        assert any(np.linalg.norm(last[:2] - q[:2]) <= PUT_BACK_RADIUS + 1e-9 for q in spots[:-2])


def test_the_suite_holds_every_kind_of_take():
    specs = [draw_spec(seed) for seed in range(200)]
    assert any(s.multi_move for s in specs) and any(s.put_back for s in specs)
    assert {s.n_cubes for s in specs} == {1, 2, 3, 4, 5}
    durations = [s.target_duration for s in specs]
    assert min(durations) < 30 and max(durations) > 900


def test_a_random_take_lasts_about_its_target():
    seed = next(s for s in range(100) if 100 < draw_spec(s).target_duration < 200)
    spec, sim = random_take(seed, NoiseModel.paper())
    assert abs(sim.demo.duration - spec.target_duration) < 0.25 * spec.target_duration
    assert len(sim.demo.events) == 2 * sum(spec.move_counts)


def test_trim_keeps_the_events_inside_and_shifts_time():
    sim = weak_point_take(3, 0)
    cut = trim(sim, 2.0, sim.demo.duration - 2.0)
    assert cut.hand.t[0] == 0.0 and cut.objects.t.min() >= 0.0
    assert len(cut.demo.events) == len(sim.demo.events)
    assert cut.demo.events[0].t == sim.demo.events[0].t - 2.0
    change_t, _ = cut.trigger.changes()
    np.testing.assert_allclose(change_t, [e.t for e in cut.demo.events])
