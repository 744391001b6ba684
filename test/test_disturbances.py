"""Wind, sensing noise and latency (core/physics/disturbances.py) and how simulator_node's engine applies them."""
from __future__ import annotations

import numpy as np
import pytest

from aerial_cap_planner.core.model.robot import ModelError
from aerial_cap_planner.core.parameters import ParameterError
from aerial_cap_planner.core.physics.disturbances import DisturbanceConfig, StateSensor, Wind, generators
from aerial_cap_planner.core.scene.scenario import load_scenario
from aerial_cap_planner.ros.simulator_engine import EngineError, SimulationEngine


def test_off_by_default():
    config = DisturbanceConfig()
    assert not config.wind and not config.sensing


def test_bad_values_are_refused():
    with pytest.raises(ParameterError):
        DisturbanceConfig(wind_gust_std=-1.0)
    with pytest.raises(ParameterError):
        DisturbanceConfig(sensor_latency=-0.01)


def test_constant_wind_is_quadratic_drag():
    wind = Wind(DisturbanceConfig(wind_velocity=(2.0, 0.0, 0.0), wind_drag=0.05), 1e-3, np.random.default_rng(0))
    np.testing.assert_allclose(wind.force(np.zeros(3)), [0.05 * 4.0, 0.0, 0.0])
    np.testing.assert_allclose(wind.force(np.array([2.0, 0.0, 0.0])), 0.0)          # moving with the air
    np.testing.assert_allclose(wind.force(np.array([0.0, 2.0, 0.0])), 0.05 * np.sqrt(8.0) * np.array([2, -2, 0]))


def test_gusts_are_seeded_with_the_configured_statistics():
    config = DisturbanceConfig(wind_gust_std=0.5, wind_gust_time_constant=0.2, disturbance_seed=7)
    dt, n = 0.01, 40000

    def series(seed_config):
        wind = Wind(seed_config, dt, generators(seed_config)[0])
        out = np.empty((n, 3))
        for k in range(n):
            out[k] = wind.air_velocity()
            wind.force(np.zeros(3))
        return out
    gusts = series(config)
    np.testing.assert_array_equal(gusts, series(config))           # the same seed, the same gusts
    assert not np.array_equal(gusts, series(DisturbanceConfig(wind_gust_std=0.5, wind_gust_time_constant=0.2,
                                                              disturbance_seed=8)))
    # 400 s of a 0.2 s process: ~1000 correlation times, the sample std within 10 % of 0.5.
    assert np.allclose(gusts.std(axis=0), 0.5, rtol=0.1)
    lag = int(0.2 / dt)
    correlation = np.mean([np.corrcoef(gusts[:-lag, i], gusts[lag:, i])[0, 1] for i in range(3)])
    assert correlation == pytest.approx(np.exp(-1.0), abs=0.08)


def test_sensor_latency_and_noise():
    config = DisturbanceConfig(sensor_latency=0.005, odom_position_noise=0.001, disturbance_seed=1)
    sensor = StateSensor(config, 1e-3, generators(config)[1], n_arm=2)
    q0 = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.7, 1.0])
    states = []
    for k in range(20):
        q = q0.copy()
        q[0] = 0.01 * k
        sensor.record(q, np.zeros(8))
        states.append(q)
    measured, _ = sensor.measure(states[-1], np.zeros(8))
    # The state of 5 steps before the latest (history of 6: the latest and the 5 before it).
    assert abs(measured[0] - states[-6][0]) < 0.006
    samples = np.array([sensor.measure(states[-1], np.zeros(8))[0][:3] - states[-6][:3] for _ in range(4000)])
    assert np.allclose(samples.std(axis=0), 0.001, rtol=0.1)
    np.testing.assert_array_equal(measured[3:], states[-6][3:])        # attitude and joints without their noise
    sensor.reset()
    again, _ = sensor.measure(q0, np.zeros(8))
    assert abs(again[0] - q0[0]) < 0.006


def test_attitude_noise_keeps_a_unit_quaternion():
    config = DisturbanceConfig(odom_attitude_noise=0.01, joint_position_noise=0.001)
    sensor = StateSensor(config, 1e-3, generators(config)[1], n_arm=2)
    q = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.7, 1.0])
    measured, _ = sensor.measure(q, np.zeros(8))
    assert np.linalg.norm(measured[3:7]) == pytest.approx(1.0)
    angle = 2.0 * np.arccos(min(1.0, abs(measured[6])))
    assert 0.0 < angle < 0.1


@pytest.mark.parametrize("engine", ["native", "mujoco"])
def test_the_engine_measures_and_blows(engine):
    """simulator_node's engine (ROS-free part): odom carries the noisy state, the wind pushes the vehicle."""
    scenario = load_scenario("pipe")
    robot = scenario.robot
    config = DisturbanceConfig(wind_velocity=(3.0, 0.0, 0.0), odom_position_noise=0.01, disturbance_seed=3)
    sim = SimulationEngine.build(engine, scenario, robot, (0.0,) * 6, "euler", ModelError(), config, 1e-3)
    calm = SimulationEngine.build(engine, scenario, robot, (0.0,) * 6, "euler", ModelError(), DisturbanceConfig(),
                                  1e-3)
    q = robot.configuration([0.0, 0.0, 3.0])
    v = np.zeros(robot.nv)
    u = robot.hover_inputs(robot.create_data(), q)
    q_calm, q_wind, v_calm, v_wind = q.copy(), q.copy(), v.copy(), v.copy()
    for k in range(200):
        q_calm, v_calm, _ = calm.step(q_calm, v_calm, u, k * 1e-3)
        q_wind, v_wind, _ = sim.step(q_wind, v_wind, u, k * 1e-3)
    assert abs(q_calm[0] - q[0]) < 1e-9
    assert q_wind[0] - q[0] > 1e-4             # blown downwind along +x
    measured, _ = sim.measured(q_wind, v_wind)
    assert 0.0 < np.abs(measured[:3] - q_wind[:3]).max() < 0.06
    assert calm.measured(q_calm, v_calm)[0] is q_calm


def test_mujoco_engine_refuses_rk4():
    scenario = load_scenario("pipe")
    with pytest.raises(EngineError, match="rk4"):
        SimulationEngine.build("mujoco", scenario, scenario.robot, (0.0,) * 6, "rk4", ModelError(),
                               DisturbanceConfig(), 1e-3)
