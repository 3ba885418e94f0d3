"""``onearm/CrawlerGoal-v1``: the request drawn per episode by the seed, in the
observation, by default one the robot makes (its envelope, a stroke made at reset); the
reward its measured error; its best action differs from request to request and is not the
corner (1, 1) (a coarse grid); Crawler-v2's lies on the box's edge."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

pytestmark = [pytest.mark.needs("gymnasium", "gym"), pytest.mark.needs("mujoco", "gym")]


def make_env(**kw):
    from onearm.env import OnearmCrawlerGoalEnv

    return OnearmCrawlerGoalEnv(**kw)


def test_goal_drawn_per_episode_from_the_range_by_the_seed():
    env = make_env(goal_dx_cm=(2.0, 6.0), goal_dheading_deg=(-3.0, 0.0))
    goals = []
    for seed in range(6):
        obs, info = env.reset(seed=seed)
        g = obs["desired_goal"]
        assert 2.0 <= g[0] <= 6.0 and -3.0 <= g[1] <= 0.0 and info["goal"] == g.tolist()
        assert "goal_action" not in info  # a heading range given: no envelope, no stroke
        goals.append(g.tolist())
    assert len({tuple(g) for g in goals}) == 6  # the reset observation is not always the same
    assert env.reset(seed=4)[0]["desired_goal"].tolist() == goals[4]
    later = [env.reset()[0]["desired_goal"].tolist() for _ in range(3)]  # unseeded: new goals
    assert len({tuple(g) for g in later}) == 3
    # the goal stays for the episode
    obs = env.step(np.zeros(2, dtype=np.float32))[0]
    assert obs["desired_goal"].tolist() == later[-1]
    assert env.reachable is None
    env.close()


def test_reachable_set_of_a_linear_robot():
    """The envelope on a made-up robot whose strokes are linear in the action: dx = 5 (s +
    1) cm, dheading = e - 2 s deg (s, e the shoulder and elbow actions): the band at each dx
    is 2 deg wide, exactly; a request inside is inverted to its action; draws stay inside."""
    from onearm.env import Reachable

    s, e = np.meshgrid(np.linspace(-1, 1, 5), np.linspace(-1, 1, 4), indexing="ij")
    reach = Reachable(np.stack([s, e], -1), np.stack([5 * (s + 1), e - 2 * s], -1))
    assert reach.dx_cm == [(0.0, 10.0)]
    assert reach.dx_within(8.0, 12.0) == [(8.0, 10.0)] and reach.dx_within(11.0, 12.0) == []
    assert reach.band(7.5) == [pytest.approx((-2.0, 0.0))]
    assert reach.band(10.0) == [pytest.approx((-3.0, -1.0))] and reach.band(10.5) == []
    assert reach.action_for((7.5, -0.25)) == pytest.approx([0.5, 0.75])
    assert reach.action_for((30.0, -2.9)) == pytest.approx([1.0, -1.0])  # the nearest stroke
    rng = np.random.default_rng(0)
    draws = np.array([reach.sample(rng, (2.0, 8.0)) for _ in range(200)])
    sh = draws[:, 0] / 5 - 1
    assert np.all((2.0 <= draws[:, 0]) & (draws[:, 0] <= 8.0))
    assert np.all(np.abs(draws[:, 1] + 2 * sh) <= 1.0 + 1e-9)
    assert draws[:, 1].std() > 0.5  # spread over the band, not on one line
    again = np.random.default_rng(0)
    assert reach.sample(again, (2.0, 8.0)) == tuple(draws[0])


@pytest.mark.slow  # the envelope (169 strokes, once per process) and 2 strokes a request
def test_default_requests_are_made_by_a_stroke_and_seeded():
    """The default build's nominal robot: each default request (dx 1..8 cm) is the true
    motion of a stroke made at reset; that stroke made again in the episode scores within
    0.5 cm of it (the reward: the IMU's estimate); the requests turn as the build does
    (clockwise, more the further); the seed reproduces them; a range beyond the robot's
    reach is refused naming it."""
    from onearm.errors import BadInput

    env = make_env()
    goals = []
    for seed in range(12):
        obs, info = env.reset(seed=seed)
        g = obs["desired_goal"]
        assert 1.0 <= g[0] <= 8.0 and info["goal"] == g.tolist()
        r = env.step(np.array(info["goal_action"], dtype=np.float32))[1]
        assert r > -0.5, (g, info["goal_action"], r)
        goals.append(g.tolist())
    goals = np.array(goals)
    assert len({tuple(g) for g in goals}) == 12 and np.ptp(goals[:, 0]) > 3.0
    long = goals[goals[:, 0] >= 4.0]
    assert np.all(long[:, 1] < -1.0) and np.corrcoef(goals.T)[0, 1] < -0.5
    first, info = env.reset(seed=5)
    again = make_env().reset(seed=5)
    assert first["desired_goal"].tolist() == goals[5].tolist()
    assert again[0]["desired_goal"].tolist() == goals[5].tolist()
    assert again[1]["goal_action"] == info["goal_action"]
    env.close()
    with pytest.raises(BadInput, match=r"goal_dx_cm \(20.0, 30.0\) is beyond this robot"):
        make_env(goal_dx_cm=(20.0, 30.0))


def test_goal_given_in_options_and_bad_goals_refused():
    from onearm.errors import BadInput

    env = make_env()
    obs, _ = env.reset(seed=0, options={"goal": [4.5, -1.0]})
    assert obs["desired_goal"].tolist() == [4.5, -1.0]
    for goal in ([float("nan"), 0.0], [60.0, 0.0]):
        with pytest.raises(BadInput, match="goal dx_cm"):
            env.reset(options={"goal": goal})
    env.close()
    for kw, match in (({"goal_dx_cm": (5.0, 2.0)}, "goal_dx_cm"),
                      ({"goal_dheading_deg": (0.0, 200.0)}, "goal_dheading_deg"),
                      ({"goal_dx_cm": 3.0}, "goal_dx_cm 3.0 is invalid"),
                      ({"heading_weight": -1.0}, "heading_weight -1.0 is invalid")):
        with pytest.raises(BadInput, match=match):
            make_env(**kw)


def test_reward_is_the_measured_error():
    env = make_env(heading_weight=2.0)
    env.reset(seed=0, options={"goal": [3.0, 0.5]})
    obs, r, term, trunc, info = env.step(np.array([0.5, 0.8], dtype=np.float32))
    dx, dh = info["dx_cm"], info["dheading_deg"]
    assert obs["achieved_goal"].tolist() == pytest.approx([dx, dh], abs=1e-5)
    assert info["error_dx_cm"] == pytest.approx(dx - 3.0, abs=1e-5)
    assert info["error_dheading_deg"] == pytest.approx(dh - 0.5, abs=1e-5)
    assert r == pytest.approx(-np.hypot(dx - 3.0, 2.0 * (dh - 0.5)), abs=1e-5)
    assert info["true_error_dx_cm"] == pytest.approx(info["true_dx_cm"] - 3.0)
    assert not term and not trunc
    # compute_reward over a batch (hindsight relabelling) agrees with the step's reward
    batch = env.compute_reward(np.stack([obs["achieved_goal"]] * 3),
                               np.array([[3.0, 0.5], [dx, dh], [0.0, 0.0]], dtype=np.float32))
    assert batch.shape == (3,) and batch[0] == pytest.approx(r) and batch[1] == pytest.approx(0, abs=1e-5)
    env.close()


def test_success_within_tolerance():
    env = make_env(tolerance_cm=0.5)
    env.reset(seed=0, options={"goal": [0.0, 0.0]})  # a stroke in the air moves nothing
    info = env.step(np.array([-1.0, -1.0], dtype=np.float32))[4]
    assert info["measured"] and info["is_success"]
    env.reset(seed=0, options={"goal": [8.0, 0.0]})
    assert not env.step(np.array([-1.0, -1.0], dtype=np.float32))[4]["is_success"]
    env.close()


@pytest.mark.slow  # 169 + 25 simulated strokes: the grid is the point
@pytest.mark.parametrize("build", [None, "straight"])
def test_straight_requests_and_the_best_action_is_not_a_corner(build):
    """A 13 x 13 grid over the action box (15 deg steps) on the nominal robot: every
    straight request of 1..8 cm (CrawlerGoal-v0's default) is made within 0.5 cm on the straight build,
    its heading too; the default build (its arm's plane turned 15 deg right) makes each
    within the grid's spacing by a stroke within 5 deg of heading, the crawl task's rule,
    but none from 4 cm on straight: its strokes turn it as they crawl;
    for requests of 2, 4 and 6 cm the best action is not the box's corner (1, 1), differs
    from goal to goal, and beats (1, 1) by more than the tolerance. For Crawler-v2 (the 5 x 5 part of
    those strokes) the best lies on the box's edge."""
    from onearm.env import OnearmCrawlerEnv

    env = make_env(robot_config=build)
    grid = np.linspace(-1.0, 1.0, 13)
    actions = [np.array(a, dtype=np.float32) for a in itertools.product(grid, grid)]
    corners = [i for i, a in enumerate(actions) if np.all(np.abs(a) == 1.0)]
    achieved = []
    env.reset(seed=0, options={"goal": [4.0, 0.0]})
    for a in actions:
        obs, r, _, _, _ = env.step(a)
        achieved.append(obs["achieved_goal"])
        assert r == pytest.approx(float(env.compute_reward(obs["achieved_goal"], [4.0, 0.0])))
    env.close()
    achieved = np.array(achieved)
    for dx in np.linspace(*env.goal_dx_cm, 15):
        if build == "straight":
            assert env.compute_reward(achieved, np.array([dx, 0.0])).max() > -0.5, dx
        else:  # the grid's strokes lie up to ~0.8 cm apart in dx (8 cm: 8.78 at -4.8 deg)
            assert np.any((np.abs(achieved[:, 0] - dx) < 1.0)
                          & (np.abs(achieved[:, 1]) <= 5.0)), dx
            near = np.abs(achieved[:, 0] - dx) < 0.5  # but not straight: it turns as it crawls
            assert dx < 4.0 or not np.any(near & (np.abs(achieved[:, 1]) < 1.0)), dx
    bests = set()
    for goal in ([2.0, 0.0], [4.0, 0.0], [6.0, 0.0]):
        rewards = env.compute_reward(achieved, np.array(goal, dtype=np.float32))
        best = int(np.argmax(rewards))
        # never the corner (1, 1); 2 cm is made best at the corner (1, -1) on both builds,
        # the shoulder down and the elbow at 0 (1.9 cm, -0.8 deg in truth on the default)
        assert best != corners[-1], (goal, actions[best])
        assert rewards[best] > rewards[corners[-1]] + 0.5  # (1, 1): the box's corner
        bests.add(best)
    assert len(bests) == 3  # each request its own stroke
    plain = OnearmCrawlerEnv(robot_config=build)
    plain.reset(seed=0)
    coarse = [np.array(a, dtype=np.float32) for a in itertools.product(grid[::3], grid[::3])]
    plain_reward = [plain.step(a)[1] for a in coarse]
    assert 1.0 in np.abs(coarse[int(np.argmax(plain_reward))])  # on the box's edge
    plain.close()


def test_flattened_for_a_box_policy():
    from gymnasium.wrappers import FlattenObservation

    env = FlattenObservation(make_env())
    obs, _ = env.reset(seed=0, options={"goal": [3.0, 0.0]})
    assert env.observation_space.shape == (9,) and obs.dtype == np.float32
    assert 3.0 in obs.tolist() and env.observation_space.contains(obs)
    env.close()
