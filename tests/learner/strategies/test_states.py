"""Each strategy's typed state survives the records (JSON) unchanged, and the learner's
state is versioned."""

import json
import math

import pytest

from onearm.errors import BadInput
from onearm.learner.state import LearnerState
from onearm.learner.strategies.best_stroke import BestStrokeState
from onearm.learner.strategies.line_search import LineState
from onearm.learner.strategies.root_search import RootState
from onearm.learner.strategies.saturation import SaturationState
from onearm.learner.strategies.trust_region import TrustState

STATES = [
    TrustState(),
    TrustState(-3.25, [0.1, -0.2, 0.3], 7),
    BestStrokeState(),
    BestStrokeState(-0.5, {"angles_deg": [1.0, 2.0], "dx_cm": 4.0, "dy_cm": 0.1,
                           "dheading_deg": -0.2}, 1),
    LineState(0.1, 0, None, math.inf),
    LineState(0.2, 3, [0.4, 0.6], -4.5, [0.6, -0.8], 2, 5, [[0.4, 0.6], [0.5, 0.5]],
              [-4.5, -4.0]),
    SaturationState(),
    SaturationState(12),
    RootState([[0.85, 1.0], [1.0, 1.0]]),
    RootState([[0.85, 1.0], [1.0, 1.0]], 1, [[0.7, 3.5, -1.5], [1.0, 3.0, -2.0]],
              [None, 3.0], True, 0.75),
]


@pytest.mark.parametrize("state", STATES, ids=lambda s: type(s).__name__)
def test_each_state_round_trips_through_json(state):
    back = type(state).from_json(json.loads(json.dumps(state.to_json())))
    assert back == state


def test_an_unset_best_is_written_as_null():
    assert TrustState().to_json()["best_loss"] is None
    assert LineState(0.1, 0, None, math.inf).to_json()["best_loss"] is None
    assert BestStrokeState().to_json()["best_miss"] is None


def after(**strategies):
    return LearnerState([0.5, -0.5], {"schedule": {}, "scale": 1.0}, {"state": 1}, {}, {},
                        3, 0.25, strategies)


KINDS = {"trust": TrustState, "reach": BestStrokeState, "line": LineState,
         "pinned": SaturationState, "root": RootState}


def test_the_learner_state_round_trips_in_the_records_order():
    s = after(pinned=SaturationState(2), reach=BestStrokeState(), trust=TrustState(1.0, [0.1], 2),
              root=RootState([[0.85, 1.0]], 0, [[0.7, 3.5, -1.5]], [None], False, 0.8))
    d = json.loads(json.dumps(s.to_record()))
    assert list(d) == ["params", "optimizer", "rng", "robot", "task", "trials", "input",
                       "trust", "reach", "pinned", "root"]
    assert LearnerState.from_record(d, KINDS) == s


def test_a_run_without_a_trust_region_records_it_as_null_and_no_line():
    d = after(reach=BestStrokeState()).to_record()
    assert d["trust"] is None and "line" not in d and "pinned" not in d and "version" not in d


def test_version_1_records_carry_no_version_and_an_unknown_version_is_one_line():
    d = after(reach=BestStrokeState()).to_record()
    assert LearnerState.from_record(d, KINDS).version == 1
    with pytest.raises(BadInput, match=r"learner state version 2, this onearm reads "
                                       r"version 1: .*start a new run") as e:
        LearnerState.from_record({**d, "version": 2}, KINDS)
    assert "\n" not in str(e.value)
