"""The --distance max line search: the best measured stroke is the network's target."""

import json

import numpy as np

from onearm.learner.explore import LineSearch
from onearm.learner.network import Network
from onearm.robots.base import Outcome
from onearm.tasks.physical import Crawl

X = 0.5


def bowl(y):
    """A loss whose minimum is at (0.8, 0.9)."""
    return float(np.sum((np.asarray(y) - [0.8, 0.9]) ** 2))


def start(y0):
    net = Network.random(20, np.random.default_rng(0), n_in=1, n_out=2)
    from onearm.learner.explore import fit_outputs

    fit_outputs(net, X, np.asarray(y0))
    ls = LineSearch(0.1)
    ls.start(net.forward(X), bowl(net.forward(X)), 1)
    return net, ls


def test_the_network_always_makes_the_best_measured_stroke():
    net, ls = start([0.3, 0.4])
    rng = np.random.default_rng(1)
    seen = []

    def stroke(y):
        seen.append(bowl(y))
        return seen[-1]

    for _ in range(30):
        y = net.forward(X)
        loss = bowl(y)
        ls.generation(y, loss, 2 * (y - [0.8, 0.9]), net, X, stroke, rng)
        # the network's next stroke is the best measured one, within fit_outputs' tolerance
        assert bowl(net.forward(X)) <= min(seen + [loss]) + 1e-3
    assert bowl(net.forward(X)) < 0.01 < bowl([0.3, 0.4])


def test_a_worse_probe_leaves_the_network_and_shrinks_the_step():
    net, ls = start([0.8, 0.9])
    before = net.get_params().copy()
    ls.generation(net.forward(X), 0.0, np.array([1.0, 0.0]), net, X, lambda y: 5.0,
                  np.random.default_rng(0))
    assert np.array_equal(net.get_params(), before)
    assert ls.step < 0.1


def test_the_incumbent_loss_is_the_mean_of_its_strokes():
    net, ls = start([0.5, 0.5])
    y = net.forward(X)
    ls.start(y, -2.0, 1)
    ls.generation(y, -1.0, np.zeros(2), net, X, lambda yp: 0.0, np.random.default_rng(0))
    assert ls.best_loss == -1.5 and ls.n == 2


def test_state_round_trip_continues_identically():
    net, ls = start([0.3, 0.4])
    ls.generation(net.forward(X), bowl(net.forward(X)), np.zeros(2), net, X, bowl,
                  np.random.default_rng(3))
    other = LineSearch(0.2)
    other.set_state(json.loads(json.dumps(ls.get_state())))
    net2 = Network.from_dict(net.to_dict())
    for a, n in ((ls, net), (other, net2)):
        a.generation(n.forward(X), bowl(n.forward(X)), np.zeros(2), n, X, bowl,
                     np.random.default_rng(4))
    assert ls.get_state() == other.get_state()
    assert np.array_equal(net.get_params(), net2.get_params())


def outcome(dx, dh):
    return Outcome(angles_deg=[0.0, 0.0], dx_cm=dx, dy_cm=0.0, dheading_deg=dh,
                   true_dx_cm=dx, true_dy_cm=0.0, true_dheading_deg=dh)


def test_max_loss_ignores_heading_within_tolerance_and_charges_1_cm_per_degree_beyond():
    task = Crawl(None, 0.1, 2.0)
    assert task.stroke_loss(outcome(3.0, 1.9)) == -3.0
    assert abs(task.stroke_loss(outcome(3.0, -4.0)) - (-1.0)) < 1e-12
