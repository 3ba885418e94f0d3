"""The generation function and the loop's refusals: divergence, goals beyond reach, the
``--distance max`` patience stop."""

import json

import numpy as np
import pytest

from onearm.config import RunConfig
from onearm.errors import BadInput
from onearm.learner.loop import generation, train
from onearm.records import read_rows
from onearm.learner.strategies.base import Strategy
from onearm.learner.strategies.goal import Unreachable
from onearm.tasks.physical import Crawl
from onearm.tasks.target import TargetAngles

AMAP_ARGS = ((0.0, 0.0), (180.0, 180.0))


def target(make_run):
    from onearm.angles import AngleMap

    amap = AngleMap(*AMAP_ARGS)
    return make_run(TargetAngles([90.0, 120.0], 1.0, amap))


def test_one_generation_strokes_once_and_steps_the_network(make_run):
    run = target(make_run)
    before = run.net.get_params().copy()
    recorded = []
    gen = generation(run, 1, recorded.append)
    assert recorded == [gen] and run.trials == 1 and run.counts() == {"main": 1}
    assert np.array_equal(gen.y, run.net.__class__.from_dict(gen.network).forward(run.x))
    assert gen.loss == run.task.loss(gen.outcome) and not gen.converged
    assert not np.array_equal(run.net.get_params(), before)  # backpropagation and the step


def test_a_strategy_that_makes_the_update_replaces_the_gradient_step(make_run):
    class Hold(Strategy):
        def update(self, run, gen):
            return True

    run = target(make_run)
    run.strategies = [Hold()]
    before = run.net.get_params().copy()
    generation(run, 1, lambda gen: None)
    assert np.array_equal(run.net.get_params(), before)


@pytest.mark.filterwarnings("ignore:overflow")
def test_a_learning_rate_that_diverges_is_one_line_naming_the_fix(tmp_path):
    # adam steps about lr per generation: two steps of 1e308 overflow the weights
    with pytest.raises(BadInput) as e:
        train(RunConfig(lr=1e308, optimizer="adam", max_generations=50), tmp_path / "r")
    assert str(e.value) == ("learning rate 1e+308 made the network diverge at generation 3: "
                            "give a smaller --lr")
    assert len(read_rows(tmp_path / "r")) == 2  # the generations before are kept


def crawl(**kw):
    return RunConfig(**{"task": "crawl", "explore_strokes": 8, "confirm_strokes": 0, **kw})


def test_a_distance_beyond_reach_is_refused_before_generation_1_leaving_nothing(
        tmp_path, BowlRobot):
    from onearm.angles import AngleMap

    # the exploration's goal check (--no-root-search): the root search has none
    cfg = crawl(required_dx_cm=60.0, root_search=False)
    task = Crawl(60.0, 0.5, 5.0)
    with pytest.raises(Unreachable, match="--distance 60 cm per stroke is beyond this robot"):
        train(cfg, tmp_path / "r", parts=(AngleMap(*AMAP_ARGS), BowlRobot(), task))
    assert not (tmp_path / "r").exists() or not any((tmp_path / "r").iterdir())


def test_the_root_search_ends_a_distance_beyond_reach_cannot_reach_in_a_few_strokes(
        tmp_path, BowlRobot):
    from onearm.angles import AngleMap
    from onearm.learner.strategies.root_search import FAR_ENDS

    cfg = crawl(required_dx_cm=60.0, explore_strokes=16, trust_region=True)
    robot = BowlRobot()
    res = train(cfg, tmp_path / "r", parts=(AngleMap(*AMAP_ARGS), robot, Crawl(60.0, 0.5, 5.0)))
    # each line's far end once (the first stroke is the first line's far end: 60 cm is
    # beyond its typical reach), then the longest of them again; no exploration stroke
    assert res.status == "cannot_reach" and res.trials == len(FAR_ENDS) + 1
    assert res.best["dx_cm"] == max(robot.peak - ((a - 100) ** 2 + (b - 80) ** 2) / 400
                                    for a, b in robot.commands)


def test_distance_max_stops_after_patience_generations_without_improvement(tmp_path,
                                                                         BowlRobot):
    from onearm.angles import AngleMap

    cfg = crawl(required_dx_cm=None, patience=5, max_generations=200, tolerance=0.5)
    task = Crawl(None, 0.5, 5.0, patience=5)
    res = train(cfg, tmp_path / "r", parts=(AngleMap(*AMAP_ARGS), BowlRobot(peak=5.0), task))
    assert res.status == "converged" and res.generations < 200
    dx = [float(r["dx_cm"]) for r in read_rows(tmp_path / "r")]
    before, recent = max(dx[:-5]), max(dx[-5:])
    assert recent - before < 0.5 and dx[-1] >= recent - 0.5  # the patience rule held
    assert not any(json.loads(line)["converged"] for line in
                   (tmp_path / "r" / "networks.jsonl").read_text().splitlines()[:-1])


def test_a_turn_is_searched_by_the_root_search_unless_told_not_to():
    from onearm.learner.loop import strategies_for
    from onearm.learner.strategies.confirm import Confirmation
    from onearm.learner.strategies.explore import Exploration
    from onearm.learner.strategies.goal import GoalCheck
    from onearm.learner.strategies.root_search import RootSearchStrategy
    from onearm.learner.strategies.trust_region import TrustRegionStrategy
    from onearm.tasks.physical import Turn

    def kinds(**kw):
        cfg = RunConfig.from_dict({"task": "turn", **kw})
        return [type(s) for s in strategies_for(cfg, Turn(cfg.turn_deg, cfg.tolerance))]

    new = kinds()
    assert RootSearchStrategy in new and Confirmation in new
    assert not {Exploration, GoalCheck, TrustRegionStrategy} & set(new)
    old = kinds(root_search=False)  # --no-root-search: the exploration learner
    assert {Exploration, GoalCheck, TrustRegionStrategy, Confirmation} <= set(old)
    assert RootSearchStrategy not in old
    # a turn within its tolerance of none: strokes that barely move, below the lines
    assert RootSearchStrategy not in kinds(turn_deg=0.0)
    # the paper's learner: no exploration, no trust region, no root search
    paper = kinds(root_search=False, explore_strokes=0, trust_region=False)
    assert not {RootSearchStrategy, Exploration, TrustRegionStrategy} & set(paper)
