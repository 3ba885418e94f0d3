"""The Gymnasium envs' common ground, on ``onearm/Crawler-v2`` mostly: registration on
import onearm, check_env and the passive checker, the action in [-1, 1], a non-finite
action refused, seeding, reward terms, constructor arguments, an unmeasurable stroke."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

pytestmark = [pytest.mark.needs("gymnasium", "gym"), pytest.mark.needs("mujoco", "gym")]

IDS = ("onearm/Crawler-v2", "onearm/CrawlerGoal-v1")


def make_env(**kw):
    from onearm.env import OnearmCrawlerEnv

    return OnearmCrawlerEnv(**kw)


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_passes_with_every_render_mode(env_id):
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import onearm  # noqa: F401  (registers the ids)

    # the render check also makes the env in each declared mode through its spec
    env = gym.make(env_id, render_mode="rgb_array", width=64, height=48,
                   disable_env_checker=True).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checker's warning fails the test
        check_env(env)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_passive_checker_is_silent(env_id):
    import gymnasium as gym

    import onearm  # noqa: F401

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(env_id, render_mode="rgb_array_list", width=64, height=48,
                       render_fps=5)  # the passive checker wraps it
        env.reset(seed=0)
        env.step(env.action_space.sample())
        assert isinstance(env.render(), list)
        env.close()


def test_import_onearm_registers_cheaply():
    code = ("import importlib.util, sys, onearm\n"
            "assert importlib.util.find_spec('gymnasium')  # a lookup imports nothing\n"
            "assert 'gymnasium' not in sys.modules\n"
            "import gymnasium\n"
            "assert gymnasium.spec('onearm/Crawler-v2').entry_point == "
            "'onearm.env:OnearmCrawlerEnv'\n"
            "assert gymnasium.spec('onearm/CrawlerGoal-v1').entry_point == "
            "'onearm.env:OnearmCrawlerGoalEnv'\n"
            "assert 'mujoco' not in sys.modules and 'onearm.env' not in sys.modules\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    # gymnasium first, onearm second: registered at once
    code = "import gymnasium, onearm; gymnasium.spec('onearm/CrawlerGoal-v1')"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


def test_old_id_names_the_new_one():
    import gymnasium as gym
    from gymnasium.error import DeprecatedEnv

    import onearm  # noqa: F401

    for old, new in (("onearm/Crawler-v1", "onearm/Crawler-v2"),
                     ("onearm/CrawlerGoal-v0", "onearm/CrawlerGoal-v1")):
        with pytest.raises(DeprecatedEnv, match=new), warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            gym.make(old)


def test_make_registered_with_time_limits():
    import gymnasium as gym

    import onearm  # noqa: F401

    env = gym.make("onearm/Crawler-v2")
    assert env.spec.max_episode_steps == 50
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert info["limits_deg"] == [[0.0, 180.0], [0.0, 180.0]] and len(info["home_deg"]) == 2
    # the home pose (60, 90) deg as an action in [-1, 1]
    assert obs[3:].tolist() == pytest.approx([-1 / 3, 0.0], abs=1e-6)
    env.close()
    assert gym.spec("onearm/CrawlerGoal-v1").max_episode_steps == 10


def test_action_box_maps_onto_each_servo_range():
    env = make_env()
    assert env.action_space.low.tolist() == [-1, -1] and env.action_space.high.tolist() == [1, 1]
    assert env.action_space.dtype == np.float32
    env.reset(seed=0)
    for action, angles in (([-1, -1], [0, 0]), ([1, 1], [180, 180]), ([0, 0.5], [90, 135]),
                           ([3, -7], [180, 0])):  # outside the box: clipped
        obs, _, _, _, info = env.step(np.array(action, dtype=np.float32))
        assert info["command_deg"] == pytest.approx(angles, abs=1e-6)
        assert obs[3:].tolist() == pytest.approx(np.clip(action, -1, 1).tolist())
    env.close()


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [0.0, np.inf], [-np.inf, np.nan]])
def test_non_finite_action_is_refused_and_nothing_moves(bad):
    from onearm.env import OnearmCrawlerGoalEnv

    for env in (make_env(), OnearmCrawlerGoalEnv()):
        env.reset(seed=0)
        before = env.robot.get_state()
        with pytest.raises(ValueError, match=r"is not finite: give 2 finite values in \[-1, 1\]"):
            env.step(np.array(bad, dtype=np.float32))
        assert env.robot.get_state() == before  # the robot did not stroke
        obs = env.step(np.zeros(2, dtype=np.float32))[0]  # and goes on as before
        values = np.concatenate([np.ravel(v) for v in (obs.values() if isinstance(obs, dict)
                                                         else [obs])])
        assert np.all(np.isfinite(values)) and env.observation_space.contains(obs)
        env.close()


def test_wrong_action_shape_is_refused():
    env = make_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action \[0.1, 0.2, 0.3\] is invalid: give 2 values"):
        env.step([0.1, 0.2, 0.3])
    env.close()


def test_same_seed_same_trajectory():
    def run(seed):
        env = make_env()
        env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [env.step(env.action_space.sample())[:2] for _ in range(3)]
        env.close()
        return [(o.tolist(), r) for o, r in out]

    assert run(5) == run(5)


def test_reward_is_measured_forward_motion_with_terms_in_info():
    env = make_env()
    env.reset(seed=0)
    _, r, term, trunc, info = env.step(np.array([2 * 150 / 180 - 1, 2 * 165 / 180 - 1],
                                                dtype=np.float32))
    assert r == pytest.approx(info["reward_forward"] + info["reward_heading"])
    assert info["reward_forward"] == info["dx_cm"]
    assert info["reward_heading"] == pytest.approx(-0.1 * abs(info["dheading_deg"]))
    assert info["true_dx_cm"] > 3.0 and info["reward_forward"] > 2.0 and info["measured"]
    assert not term and not trunc


def test_constructor_arguments_reach_the_robot(tmp_path):
    from onearm.errors import BadInput
    from onearm.robots.sim.physics import model_path

    cfg = tmp_path / "strong.toml"
    cfg.write_text("[params]\nmass_servo_kg = 0.045\ntorque_scale = 2.0\n")
    env = make_env(xml_path=model_path(), imu={"sample_hz": 250.0, "gyro_range_dps": 1000},
                   stroke={"rest_start_s": 0.2}, robot_config=str(cfg), variant=3)
    env.reset(seed=0)
    assert env.robot.imu.config.sample_hz == 250.0 and env.robot.imu.config.gyro_range_dps == 1000
    assert env.robot.gait.rest_start_s == 0.2
    assert env.robot.params["torque_scale"] == 2.0 and env.robot.params.variant == 3
    env.close()
    with pytest.raises(BadInput, match="unknown field 'rate'"):
        make_env(imu={"rate": 250})
    for kw, match in (({"heading_cost": float("nan")}, "heading_cost nan is invalid"),
                      ({"width": 0}, "width 0 is invalid"),
                      ({"render_fps": 0}, "render_fps 0 is invalid"),
                      ({"render_mode": "human"}, "render_mode 'human' is unknown"),
                      ({"variant": -1}, "variant -1 is invalid")):
        with pytest.raises(BadInput, match=match):
            make_env(**kw)


def test_unmeasurable_stroke_stays_in_the_observation_space():
    from onearm.env import OnearmCrawlerGoalEnv

    # judged right after the arm's return move, while the arm still swings back
    quick = {"settle_s": 0.0, "settle_end_s": 0.0, "rest_end_s": 0.05, "max_settle_s": 0.05}
    action = np.array([2 * 170 / 180 - 1, 2 * 60 / 180 - 1], dtype=np.float32)
    env = make_env(stroke=quick)
    env.reset(seed=0)
    obs, r, _, _, info = env.step(action)
    assert not info["measured"] and np.isnan(info["dx_cm"]) and np.isfinite(info["true_dx_cm"])
    assert env.observation_space.contains(obs) and obs[:3].tolist() == [0.0, 0.0, 0.0]
    assert r == 0.0
    env.close()
    env = OnearmCrawlerGoalEnv(stroke=quick)
    env.reset(seed=0, options={"goal": [3.0, 0.0]})
    obs, r, _, _, info = env.step(action)
    assert not info["measured"] and env.observation_space.contains(obs)
    assert obs["achieved_goal"].tolist() == [0.0, 0.0] and r == pytest.approx(-3.0)
    assert not info["is_success"]
    env.close()
