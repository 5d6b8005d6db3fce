"""The simulated camera: pose bias while carried, and the camera's own error at events."""

import numpy as np

from teach.sim.score import SUCCESS_RADIUS, camera_alone
from teach.sim.sensors import NoiseModel, carried_bias
from teach.sim.takes import simulate_table_task


def test_carried_bias_goes_from_one_rest_to_the_next():
    t = np.arange(8, dtype=float)
    held = np.array([0, 0, 1, 1, 1, 0, 0, 0], dtype=bool)
    rest_a, rest_b = np.array([0.01, 0.0, 0.0]), np.array([0.0, 0.02, 0.0])
    bias = np.array([rest_a, rest_a, [9, 9, 9], [9, 9, 9], [9, 9, 9], rest_b, rest_b, rest_b])
    out = carried_bias(bias, held, t)
    np.testing.assert_allclose(out[:2], [rest_a, rest_a])
    np.testing.assert_allclose(out[5:], [rest_b] * 3)
    # Held from t=2 to 4 between the rest left at t=1 and the rest reached at t=5.
    for k in (2, 3, 4):
        w = (k - 1) / 4
        np.testing.assert_allclose(out[k], (1 - w) * rest_a + w * rest_b)


def test_carried_bias_at_the_ends_of_the_take_keeps_the_rest_it_touches():
    t = np.arange(5, dtype=float)
    held = np.array([1, 1, 0, 0, 1], dtype=bool)
    rest = np.array([0.0, 0.0, 0.005])
    bias = np.array([[1.0, 1, 1], [1, 1, 1], rest, rest, [2, 2, 2]])
    out = carried_bias(bias, held, t)
    np.testing.assert_allclose(out, [rest] * 5)


def test_camera_alone_is_the_error_of_the_detections_at_each_rest():
    sim = simulate_table_task(3, 0)
    score = camera_alone(sim.demo, sim.objects)
    assert score.horizontal.shape == (len(sim.demo.events),)
    # The camera's error is the paper's 0.1–18.8 mm at most.
    assert np.all(score.spatial <= NoiseModel.paper().camera_max_error + 0.002)
    assert score.success and np.all(score.horizontal < SUCCESS_RADIUS)
    # A camera blind to the first event's cube during its rest makes that event unknown.
    first = sim.demo.events[0]
    keep = ~((sim.objects.ids == first.cube_id) & (sim.objects.t <= first.t))
    blind = type(sim.objects)(
        t=sim.objects.t[keep], ids=sim.objects.ids[keep], p=sim.objects.p[keep]
    )
    assert np.isinf(camera_alone(sim.demo, blind).horizontal[0])


def test_hard_imu_doubles_the_imu_and_keeps_the_paper_camera():
    paper, hard, imu = NoiseModel.paper(), NoiseModel.hard(), NoiseModel.named("hard-imu")
    assert imu.imu_mean_error == hard.imu_mean_error and imu.imu_offset == hard.imu_offset
    assert imu.camera_bias == paper.camera_bias
    assert imu.camera_max_error == paper.camera_max_error
