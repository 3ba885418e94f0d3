"""bench/prior.py: the prior's targets are the strokes of least mean squared miss over its
robots, along one path; the network fitted to them gives them back, and a prior written
once is read back by ``load`` and asked for a distance by ``stroke``. No simulator: the
robots' landscapes here are made up."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))

import prior  # noqa: E402  (bench/prior.py, which puts src on the path itself)


def _landscapes():
    """Two robots on a 10-degree grid: dx grows with the shoulder, one robot's by half as
    much again as the other's; the elbow does nothing."""
    s_ax = np.arange(90.0, 181.0, 10.0)
    e_ax = np.arange(90.0, 181.0, 10.0)
    base = (s_ax - 90.0) / 10.0  # 0..9 cm
    dx = np.stack([np.repeat(base[:, None], len(e_ax), 1) * k for k in (1.0, 1.5)])
    return (s_ax, e_ax), dx


def test_targets_minimize_the_mean_squared_miss_over_the_robots():
    axes, dx = _landscapes()
    (s, e, rms), = prior.targets(axes, dx, [5.0])
    # mean of (a (s-90)/10 - 5)^2 over a in {1, 1.5}: least at (s-90)/10 = 5 (1+1.5)/(1+2.25)
    want = 90.0 + 10.0 * 5.0 * 2.5 / 3.25
    assert abs(s - want) <= 1.0  # the 2-degree fine grid
    u = (s - 90.0) / 10.0
    assert rms == pytest.approx(np.sqrt(np.mean([(u - 5.0) ** 2, (1.5 * u - 5.0) ** 2])))
    assert 90.0 <= e <= 180.0


def test_targets_follow_one_path_across_distances():
    axes, dx = _landscapes()
    tg = prior.targets(axes, dx, np.arange(1.0, 6.01, 0.25))
    shoulders = [s for s, _, _ in tg]
    elbows = {e for _, e, _ in tg}
    assert shoulders == sorted(shoulders)  # more dx, more shoulder
    assert len(elbows) == 1  # the elbow does nothing: it stays where it started


def test_a_prior_written_is_read_back_and_gives_its_strokes(tmp_path):
    xs = np.linspace(0.0, 1.0, 9)
    ys = np.stack([0.5 + 0.4 * xs, 0.9 - 0.3 * xs], 1)
    net = prior.fit(xs, ys, hidden=6, seed=0, steps=1500)
    path = tmp_path / "prior.json"
    path.write_text(json.dumps({"network": net.to_dict(), "range_cm": [0.5, 10.0]}))
    p = prior.load(path)
    assert prior.input_of(p, 0.5) == 0.0 and prior.input_of(p, 30.0) == 1.0
    got = prior.stroke(p, 0.5 + 9.5 * 0.5)  # the middle of its range
    assert np.max(np.abs(got - ys[4])) < 0.02
