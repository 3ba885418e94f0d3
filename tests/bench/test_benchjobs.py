"""bench/_benchjobs.py and the run machinery of bench/stroke_benchmark.py: results saved as
each job finishes, resumed without rerunning, pinned to the code that made them (other
code refused), the plan's counts and cost, the bars and the with/without-prior table.
Only tuning robots are run; no held-out robot is touched."""

import argparse
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))


def _load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "bench" / f"{name}.py")
    mod = sys.modules[name] = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


bj = _load("_benchjobs")
sb = _load("stroke_benchmark")

IDENT = {"commit": "a" * 40, "clean": True, "code": "0123456789abcdef", "env": "python x"}


def _job(robot, label="diagonal rule", settings=None, start="user"):
    return dict(budget=100, tol=0.5, heading_tol=5.0, prior=None, label=label,
                settings=settings or {}, robot=robot, seed=0, start=start, distance=4.0,
                group="4")


def _fake(calls):
    def fn(j):
        calls.append(j["robot"])
        return {**{k: j[k] for k in ("label", "settings", "robot", "seed", "start",
                                     "distance", "group")},
                "status": "converged", "strokes": j["robot"] % 7 + 3, "converged": True,
                "true_ok": True, "true_dx_cm": 4.0, "true_dheading_deg": 0.0,
                "robot_s": 1.0, "wall_s": 0.5, "cpu_s": 0.25}
    return fn


def _same(j):
    return bj.job_key("x", j)


def test_results_are_saved_as_they_finish_and_a_resume_runs_only_the_rest(tmp_path):
    path = tmp_path / "r.jsonl"
    jobs = [_job(i) for i in range(5)]
    calls = []
    boom = _fake(calls)

    def dies_at_3(j):
        if j["robot"] == 3:
            raise KeyboardInterrupt
        return boom(j)

    with pytest.raises(KeyboardInterrupt):
        bj.run_jobs(jobs, "tuning", dies_at_3, bj.Results(path, IDENT, ["a"]), 1, None, _same)
    lines = bj.read_lines(path)
    assert [ln["kind"] for ln in lines] == ["run", "result", "result", "result"]
    assert all(ln["identity"] == IDENT for ln in lines)
    calls.clear()
    again = bj.run_jobs(jobs, "tuning", boom, bj.Results(path, IDENT, ["b"]), 1, None, _same)
    assert calls == [3, 4]
    fresh = bj.run_jobs(jobs, "tuning", _fake([]), None, 1, None, _same)
    assert again == fresh
    assert len([ln for ln in bj.read_lines(path) if ln["kind"] == "result"]) == 5


def test_a_half_written_last_line_is_not_counted_and_is_cut_before_the_next(tmp_path):
    path = tmp_path / "r.jsonl"
    store = bj.Results(path, IDENT, [])
    bj.run_jobs([_job(1)], "tuning", _fake([]), store, 1, None, _same)
    whole = path.read_bytes()
    path.write_bytes(whole + b'{"kind": "result", "phase": "tuning", "ke')
    assert bj.read_lines(tmp_path / "none") == []
    assert len(bj.read_lines(path)) == 2
    calls = []
    bj.run_jobs([_job(1), _job(2)], "tuning", _fake(calls), bj.Results(path, IDENT, []), 1,
                None, _same)
    assert calls == [2]
    assert all(json.loads(raw) for raw in path.read_bytes().splitlines())


def test_a_file_that_is_not_a_results_file_is_refused_in_one_line(tmp_path):
    path = tmp_path / "old.json"
    path.write_text(json.dumps({"argv": [], "budget": 100, "results": []}) + "\n")
    with pytest.raises(bj.RefusedResults) as e:
        bj.Results(path, IDENT, [])
    assert "line 1" in str(e.value) and "\n" not in str(e.value)
    # the benchmark's earlier --json file: one object, no newline; refused, not cut away
    text = json.dumps({"argv": [], "budget": 100, "results": [{"strokes": 5}]})
    path.write_text(text)
    with pytest.raises(bj.RefusedResults) as e:
        bj.Results(path, IDENT, [])
    assert "\n" not in str(e.value) and path.read_text() == text


def test_results_of_other_code_are_refused_naming_both(tmp_path):
    path = tmp_path / "r.jsonl"
    bj.run_jobs([_job(1)], "tuning", _fake([]), bj.Results(path, IDENT, []), 1, None, _same)
    other = {**IDENT, "code": "fedcba9876543210", "commit": "b" * 40}
    with pytest.raises(bj.RefusedResults) as e:
        bj.Results(path, other, [])
    msg = str(e.value)
    assert "0123456789abcdef" in msg and "fedcba9876543210" in msg and "\n" not in msg
    # another commit of the same code (a documentation commit) resumes
    bj.Results(path, {**IDENT, "commit": "c" * 40}, [])
    # and --merge refuses files of two codes
    p2 = tmp_path / "r2.jsonl"
    bj.run_jobs([_job(2)], "tuning", _fake([]), bj.Results(p2, other, []), 1, None, _same)
    with pytest.raises(bj.RefusedResults, match="other code"):
        bj.load_merged([path, p2])
    ident, lines, argvs = bj.load_merged([path, path])
    assert ident["code"] == IDENT["code"] and len(lines) == 1


def test_the_code_hash_follows_the_files_that_decide_results(tmp_path):
    (tmp_path / "src/onearm/sub").mkdir(parents=True)
    (tmp_path / "bench").mkdir()
    (tmp_path / "src/onearm/sub/a.py").write_text("x = 1\n")
    (tmp_path / "bench/stroke_benchmark.py").write_text("y = 1\n")
    (tmp_path / "bench/other.py").write_text("z = 1\n")
    (tmp_path / "README.md").write_text("text\n")
    prior = tmp_path / "prior.json"
    prior.write_text("{}")
    h0 = bj.code_hash(tmp_path)
    (tmp_path / "README.md").write_text("other text\n")
    (tmp_path / "bench/other.py").write_text("z = 2\n")
    (tmp_path / "src/onearm/sub/__pycache__").mkdir()
    (tmp_path / "src/onearm/sub/__pycache__/a.pyc").write_bytes(b"\0")
    assert bj.code_hash(tmp_path) == h0
    (tmp_path / "src/onearm/sub/a.py").write_text("x = 2\n")
    h1 = bj.code_hash(tmp_path)
    assert h1 != h0
    (tmp_path / "bench/stroke_benchmark.py").write_text("y = 2\n")
    assert bj.code_hash(tmp_path) != h1
    assert bj.code_hash(tmp_path, prior) != bj.code_hash(tmp_path)


def test_git_state_clean_and_dirty(tmp_path):
    def git(*a):
        subprocess.run(["git", "-C", str(tmp_path), *a], check=True, capture_output=True)

    (tmp_path / "src/onearm").mkdir(parents=True)
    (tmp_path / "src/onearm/a.py").write_text("x = 1\n")
    (tmp_path / "notes.md").write_text("n\n")
    git("init", "-q")
    git("add", "-A")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "c")
    commit, clean = bj.git_state(tmp_path)
    assert len(commit) == 40 and clean
    (tmp_path / "results.jsonl").write_text("")  # an untracked results file: still clean
    assert bj.git_state(tmp_path)[1]
    (tmp_path / "src/onearm/new.py").write_text("")  # untracked code: dirty
    assert not bj.git_state(tmp_path)[1]
    (tmp_path / "src/onearm/new.py").unlink()
    (tmp_path / "notes.md").write_text("changed\n")  # a tracked change anywhere: dirty
    assert not bj.git_state(tmp_path)[1]
    assert bj.git_state(tmp_path / "nowhere") == ("unknown", False)


def test_compare_ignores_only_the_times(tmp_path):
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    bj.run_jobs([_job(1), _job(2)], "t", _fake([]), bj.Results(a, IDENT, []), 1, None, _same)
    fake = _fake([])

    def slower(j):
        return {**fake(j), "wall_s": 9.0, "cpu_s": 8.0}

    bj.run_jobs([_job(2), _job(1)], "t", slower, bj.Results(b, IDENT, []), 1, None, _same)
    same, line = bj.compare(a, b)
    assert same, line

    def other(j):
        return {**fake(j), "strokes": 99} if j["robot"] == 2 else fake(j)

    c = tmp_path / "c.jsonl"
    bj.run_jobs([_job(1), _job(2)], "t", other, bj.Results(c, IDENT, []), 1, None, _same)
    same, line = bj.compare(a, c)
    assert not same and "strokes" in line


def test_twins_run_once_and_are_saved_under_each_label(tmp_path):
    calls = []
    a = _job(1, label="onearm, defaults")
    b = _job(1, label=sb.TUNED)
    out = bj.run_jobs([a, b], "tuning", _fake(calls), bj.Results(tmp_path / "r", IDENT, []),
                      1, None, sb.same_run)
    assert calls == [1]
    assert [r["label"] for r in out] == ["onearm, defaults", sb.TUNED]
    # a peer's rows are never twins: each has its own random stream
    assert sb.same_run(_job(1, "TPE")) != sb.same_run(_job(1, "CMA-ES"))
    assert sb.same_run(_job(1, "onearm, --no-root-search --optimizer lm")) == sb.same_run(
        _job(1, sb.TUNED, {"root_search": False, "optimizer": "lm"}))


def test_every_tuned_learner_has_as_many_candidates_as_the_peers():
    peers = {len(c) for lb, (kind, _, c) in sb.LEARNERS.items()
             if kind not in ("onearm", "prior_curve")}
    assert peers == {len(sb.LEARNERS[sb.TUNED][2])}
    assert sb.LEARNERS[sb.TUNED][2][0] == {} and sb.LEARNERS[sb.DEFAULTS][2] == [{}]


def test_the_plan_counts_and_prices_the_jobs():
    jobs = [_job(i, label=lb) for lb in ("diagonal rule", "TPE") for i in range(4)]
    done = {bj.job_key("tuning", jobs[0]): {}}
    measured = [{"label": "diagonal rule", "start": "user", "cpu_s": 2.0},
                {"label": "TPE", "start": "nothing", "cpu_s": 10.0}]
    text = bj.plan([("tuning", jobs)], done, sb.same_run, measured, 2,
                   [("limit grids", 3, 4.0)])
    assert "| diagonal rule | user | 4 | 1 | 3 | 2.0 | 0.00 |" in text
    assert "| TPE | user | 4 | 0 | 4 | 10.0 | 0.01 |" in text
    total = (3 * 2.0 + 4 * 10.0 + 3 * 4.0) / 3600
    assert f"1 of 8 jobs done; to run: {total:.2f} CPU h, {total / 2:.2f} h on 2" in text


def _r(label, robot, strokes, status="converged", start="user", settings=None, ok=True):
    return {"label": label, "settings": settings or {}, "robot": robot, "seed": 0,
            "start": start, "distance": 4.0, "group": "4", "status": status,
            "strokes": strokes, "converged": status == "converged",
            "true_ok": ok and status == "converged", "robot_s": 6.0 * strokes}


def test_the_bars_pass_only_when_every_bar_is_met():
    wins = [_r(sb.DEFAULTS, i, 4) for i in range(50)] + [_r("TPE", i, 20) for i in range(50)]
    text = sb.table(wins, 100, np.random.default_rng(0))
    assert "fewer strokes than every peer, interval above zero: yes" in text
    assert "NO" not in text
    cr = [_r(sb.DEFAULTS, 0, 30, "cannot_reach")] + wins[1:]
    text = sb.table(cr, 100, np.random.default_rng(0))
    assert "converged 49/50 (>= 98 %: yes)" in text
    assert "cannot_reach where a peer converged 1 (NO)" in text
    loses = [_r(sb.DEFAULTS, i, 20) for i in range(50)] + [_r("TPE", i, 4) for i in range(50)]
    text = sb.table(loses, 100, np.random.default_rng(0))
    assert "interval above zero: NO (not against: TPE)" in text


def test_the_table_is_the_same_whatever_order_the_results_come_in():
    # a run prints results in the order they finished, a merge in the file's (with these
    # strokes the median's interval drawn in the results' order differed)
    rng = np.random.default_rng(7)
    rs = [_r(lb, i, int(k)) for lb in (sb.DEFAULTS, "TPE")
          for i, k in enumerate(rng.integers(3, 60, 40))]
    shuffled = [rs[k] for k in rng.permutation(len(rs))]
    assert sb.table(shuffled, 100, np.random.default_rng(0)) == sb.table(
        rs, 100, np.random.default_rng(0))


@pytest.mark.needs("matplotlib", "plots")
def test_the_figure_draws_each_learners_chosen_settings(tmp_path, monkeypatch):
    drawn = []
    import matplotlib.axes

    real = matplotlib.axes.Axes.step
    monkeypatch.setattr(matplotlib.axes.Axes, "step", lambda self, *a, **k: (
        drawn.append(k["label"]), real(self, *a, **k))[1])
    rs = ([_r(sb.DEFAULTS, i, 4) for i in range(3)] + [_r(sb.TUNED, i, 4) for i in range(3)]
          + [_r("TPE", i, 20, settings={"n_startup": 5}) for i in range(3)])
    sb.plot(rs, 100, tmp_path / "f.png")
    assert drawn == [sb.DEFAULTS, "TPE"] and (tmp_path / "f.png").exists()
    first = sb.LEARNERS["TPE"][2][0]  # tuning: every candidate ran; its first one is drawn
    tuning = rs[:3] + [_r("TPE", i, 20 + 10 * k, settings=c)
                       for k, c in enumerate(sb.LEARNERS["TPE"][2]) for i in range(3)]
    drawn.clear()
    scored = []
    monkeypatch.setattr(sb, "score", lambda r, budget, real=sb.score: (
        scored.append((r["label"], r["settings"])), real(r, budget))[1])
    sb.plot(tuning, 100, tmp_path / "g.png")
    assert drawn == [sb.DEFAULTS, "TPE"] and first != {}
    assert [s for lb, s in scored if lb == "TPE"] == [first] * 3


def test_with_and_without_the_prior_is_paired_on_the_same_robots():
    rs = ([_r(sb.DEFAULTS, i, 25, start="nothing") for i in range(6)]
          + [_r(sb.DEFAULTS, i, 5, start="prior") for i in range(6)]
          + [_r("TPE", i, 12, start="prior") for i in range(6)])
    text = sb.table(rs, 100, np.random.default_rng(0))
    assert "with and without the prior, distance 4 cm" in text
    assert f"| {sb.DEFAULTS} | 25 | 5 | -20.0 [-20.0, -20.0], 6 / 0 / 0 |" in text
    assert "| TPE |" not in text.split("with and without")[1]  # no start to pair with


def test_a_held_out_run_from_a_dirty_tree_is_refused(monkeypatch, capsys):
    monkeypatch.setattr(sb, "LEARNERS", dict(sb.LEARNERS))
    monkeypatch.setattr(sb._benchjobs, "identity", lambda *a: {**IDENT, "clean": False})

    def never(*a):
        raise AssertionError("a held-out robot was asked for")

    monkeypatch.setattr(sb, "held_out", never)
    monkeypatch.setattr(sb, "run_all", never)
    with pytest.raises(SystemExit):
        sb.main(["--heldout-seed", "123456789", "--learners", "diagonal", "--json", "x"])
    assert "the tree is not clean" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.needs("mujoco", "sim")
def test_a_real_run_resumes_to_the_same_results_and_ray_matches_local(tmp_path, monkeypatch):
    """The diagonal rule and onearm's defaults on two tuning robots (at most 10 strokes
    each): saved, resumed with nothing to do, then the same jobs on a new local Ray
    instance, compared exactly."""
    monkeypatch.setattr(sb, "LEARNERS", dict(sb.LEARNERS))
    args = ["--tuning-only", "--tune-robots", "2", "--candidates", "1", "--starts", "user",
            "--learners", "diagonal", "onearm, defaults", "--budget", "10", "--workers", "1", "--figure", str(tmp_path / "f.png")]
    local, ray_file = tmp_path / "local.jsonl", tmp_path / "ray.jsonl"
    assert sb.main(args + ["--json", str(local)]) == 0
    n = len(bj.read_lines(local))
    assert sb.main(args + ["--resume", str(local)]) == 0
    assert [ln["kind"] for ln in bj.read_lines(local)[n:]] == ["run"]  # nothing rerun
    pytest.importorskip("ray")
    import ray

    try:
        assert sb.main(args + ["--ray", "local", "--json", str(ray_file)]) == 0
    finally:
        ray.shutdown()
    same, line = bj.compare(local, ray_file)
    assert same, line


def test_a_worker_of_other_code_is_refused(tmp_path):
    fake = _fake([])

    def elsewhere(j):
        return {**fake(j), "code": "ffffffffffffffff"}

    with pytest.raises(bj.RefusedResults, match="a worker ran other code"):
        bj.run_jobs([_job(1)], "t", elsewhere, bj.Results(tmp_path / "r", IDENT, []), 1,
                    None, _same)
    assert [ln["kind"] for ln in bj.read_lines(tmp_path / "r")] == ["run"]


def test_a_held_out_run_must_save_its_results(monkeypatch, capsys):
    monkeypatch.setattr(sb, "LEARNERS", dict(sb.LEARNERS))
    monkeypatch.setattr(sb, "run_all", None)
    with pytest.raises(SystemExit):
        sb.main(["--heldout-seed", "123456789", "--learners", "diagonal"])
    assert "give --json FILE" in capsys.readouterr().err


def test_plan_of_a_final_run_names_no_held_out_robot(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sb, "LEARNERS", dict(sb.LEARNERS))
    costs = tmp_path / "costs.jsonl"
    bj.run_jobs([_job(1)], "tuning", _fake([]), bj.Results(costs, IDENT, []), 1, None, _same)
    monkeypatch.setattr(sb, "held_out", None)  # a plan without a seed never asks for one
    assert sb.main(["--plan", "--robots", "3", "--robots-other", "2", "--tune-robots", "2",
                    "--candidates", "2", "--starts", "user", "--learners", "diagonal",
                    "--distances", "4", "limit", "--costs", str(costs)]) == 0
    out = capsys.readouterr().out
    assert "| diagonal rule | user | 4 | 0 | 4 | 0.2 | 0.00 |" in out  # tuning: 2 x 2
    assert "| diagonal rule | user | 5 | 0 | 5 | 0.2 | 0.00 |" in out  # final: 3 + 2
    assert "limit grids (each robot's best stroke) to compute: 2 (not measured)" in out
    assert "0 of 9 jobs done" in out


def _all_fine(j):
    return _fake([])(j)


def _fails_at_2(j):
    if j["robot"] == 2:
        raise ValueError("job 2 failed")
    return _fake([])(j)


def test_a_failed_worker_job_keeps_the_finished_and_drops_the_rest(tmp_path):
    path = tmp_path / "r.jsonl"
    jobs = [_job(i) for i in range(40)]
    with pytest.raises(ValueError, match="job 2 failed"):
        bj.run_jobs(jobs, "t", _fails_at_2, bj.Results(path, IDENT, []), 2, None, _same)
    saved = [ln["result"]["robot"] for ln in bj.read_lines(path) if ln["kind"] == "result"]
    assert 2 not in saved and len(saved) < 40
    out = bj.run_jobs(jobs, "t", _all_fine, bj.Results(path, IDENT, []), 2, None, _same)
    assert [r["robot"] for r in out] == list(range(40))


@pytest.mark.slow
@pytest.mark.needs("mujoco", "sim")
@pytest.mark.parametrize("start", ["nothing", "user"])
def test_every_row_runs_from_every_start(start):
    """Each learner's job, 3 strokes on a tuning robot: it runs and scores (the rows of
    onearm once crashed from the user's stroke, unseen until a long run)."""
    for label, (kind, _, cands) in sb.LEARNERS.items():
        if kind == "prior_curve":
            continue
        r = sb.job(dict(_job(sb.TUNE_BASE + 1, label, cands[-1], start), budget=3))
        assert r["strokes"] <= 3, (label, r["strokes"])
        assert r["status"] in ("converged", "budget", "cannot_reach", "not_converged") or \
            r["status"].startswith("refused: "), (label, r["status"])
        assert r["code"] == bj.worker_code(None)


def test_plan_calibrate_prices_with_one_job_per_learner_and_start(monkeypatch, capsys):
    monkeypatch.setattr(sb, "LEARNERS", dict(sb.LEARNERS))
    ran = []

    def fake_run_all(jobs, args, phase="tuning", store=None):
        ran.extend((j["label"], j["start"], j["robot"], json.dumps(j["settings"]))
                   for j in jobs)
        return [{**_all_fine(j), "cpu_s": 3.0} for j in jobs]

    monkeypatch.setattr(sb, "run_all", fake_run_all)
    assert sb.main(["--plan", "--calibrate", "--tuning-only", "--tune-robots", "3",
                    "--starts", "nothing", "user", "--learners", "TPE", "grid"]) == 0
    assert sorted(ran) == sorted((lb, st, sb.TUNE_BASE, json.dumps(sb.LEARNERS[lb][2][0]))
                                 for lb in ("TPE", "grid then refine")
                                 for st in ("nothing", "user"))
    out = capsys.readouterr().out
    assert "| TPE | nothing | 12 | 0 | 12 | 3.0 | 0.01 |" in out


def test_the_converged_bar_is_repeated_on_the_robots_that_can_make_the_distance():
    """A robot on which no stroke reaches the confirmation rule's centre is left out of
    the second converged bar, and named; the first bar still counts it."""
    rs = ([_r(sb.DEFAULTS, 0, 100, "budget")] + [_r(sb.DEFAULTS, i, 4) for i in range(1, 50)]
          + [_r("TPE", i, 20) for i in range(1, 50)])
    able = {("4", 0): {"able": True, "able_centre": False}}
    text = sb.table(rs, 100, np.random.default_rng(0), able)
    assert "converged 49/50 (>= 98 %: yes)" in text
    assert ("within tolerance 50 of 50, within the confirmation rule's centre 49 (not found "
            "on 0); converged on those within the centre 49/49 (>= 98 %: yes)") in text
    assert "within the confirmation rule's centre" not in sb.table(
        rs, 100, np.random.default_rng(0))


def test_reachability_is_searched_once_for_robots_no_learner_made_and_saved(tmp_path,
                                                                            monkeypatch):
    calls = []

    def fake_able(a):
        calls.append(a["robot"])
        return {"group": a["group"], "robot": a["robot"], "distance": a["distance"],
                "able": False, "able_centre": False, "strokes": 1, "cpu_s": 0.0}

    monkeypatch.setattr(sb, "able", fake_able)
    monkeypatch.setattr(sb, "ProcessPoolExecutor", _SerialPool)
    args = argparse.Namespace(tolerance=0.5, heading_tol=5.0, grid_step=10.0, workers=1)
    rs = [_r(sb.DEFAULTS, 0, 100, "budget"), _r("TPE", 0, 100, "budget"),
          _r(sb.DEFAULTS, 1, 100, "budget"), _r("TPE", 1, 9)]
    store = bj.Results(tmp_path / "r.jsonl", IDENT, ["x"])
    got = sb.able_saved(rs, args, store)
    assert calls == [0]  # robot 1 was made by TPE
    assert got[("4", 1)]["by"] == "a learner" and got[("4", 0)]["by"] == "grid"
    again = sb.able_saved(rs, args, bj.Results(tmp_path / "r.jsonl", IDENT, ["x"]))
    assert calls == [0] and again[("4", 0)]["able"] is False
    assert bj.able_lines([tmp_path / "r.jsonl"])[("4", 0)]["able_centre"] is False


class _SerialPool:
    def __init__(self, *a):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *a):
        return False

    def map(self, fn, it):
        return map(fn, it)


@pytest.mark.needs("mujoco", "sim")
def test_the_reachability_search_finds_a_reachable_distance_and_not_an_impossible_one():
    """On a coarse grid (25 strokes) of a tuning robot: 4 cm is made (within the centre,
    by the grid or the bisection), 30 cm is not."""
    a = dict(group="4", robot=sb.TUNE_BASE, tol=0.5, heading_tol=5.0, step=45.0)
    yes = sb.able({**a, "distance": 4.0})
    assert yes["able"] and yes["able_centre"]
    assert abs(yes["able_centre_stroke"][2] - 4.0) <= 0.25
    no = sb.able({**a, "distance": 30.0})
    assert not no["able"] and not no["able_centre"] and no["strokes"] == 25


@pytest.mark.needs("threadpoolctl", "bench")
@pytest.mark.needs("scipy", "bench")
def test_a_job_runs_on_one_blas_thread_as_a_ray_task_does(monkeypatch):
    # a local worker's BLAS threads summed a GP's products in another order than a Ray
    # task's one thread: its converged stroke's truth differed by 3.5e-8 cm
    from threadpoolctl import threadpool_info

    seen = []
    monkeypatch.setattr(sb, "_job", lambda a: seen.append(
        {i["num_threads"] for i in threadpool_info()}) or {"ok": a})
    assert sb.job({"x": 1}) == {"ok": {"x": 1}} and seen == [{1}]


@pytest.mark.needs("threadpoolctl", "bench")
@pytest.mark.needs("sklearn", "bench")
def test_a_fresh_worker_loads_its_libraries_on_one_thread(tmp_path):
    # in a new process (a local worker's first job), the libraries a job loads itself
    # (scipy's own BLAS, scikit-learn's OpenMP) are on one thread too
    script = tmp_path / "fresh.py"
    script.write_text(
        "import importlib.util, json, sys\n"
        f"sys.path.insert(0, {str(ROOT / 'bench')!r})\n"
        f"spec = importlib.util.spec_from_file_location('sb', {str(ROOT / 'bench' / 'stroke_benchmark.py')!r})\n"
        "sb = importlib.util.module_from_spec(spec); spec.loader.exec_module(sb)\n"
        "def body(a):\n"
        "    import scipy.optimize, sklearn.gaussian_process\n"
        "    from threadpoolctl import threadpool_info\n"
        "    return sorted({i['num_threads'] for i in threadpool_info()})\n"
        "sb._job = body\n"
        "print(json.dumps(sb.job({})))\n")
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         env=env, check=True)
    assert json.loads(out.stdout) == [1]
