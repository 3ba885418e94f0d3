"""Gymnasium env speed: steps (strokes) per second of Crawler-v2 and CrawlerGoal-v1.

Run: .venv/bin/python bench/env_speed.py [--steps 100] [--repeats 3] [--before 12fd90b]

Each repeat steps the same seeded random actions through, in one process:
``SimRobot.perform`` alone (no trace: what every env step costs at least), the envs as
``gymnasium.make`` gives them (time limit, passive checker; their resets every 50 and 10
steps included), and Crawler-v2 rendering ``rgb_array_list`` at its default 20 frames per
simulated second and 320 x 240 (on a fifth of the steps: MuJoCo's renderer with
``MUJOCO_GL=egl``, otherwise the matplotlib view). ``--before COMMIT`` adds the env.py of
that commit (``onearm/Crawler-v1``, actions in [0, 1], rescaled), loaded from git.
Times are the process's CPU time, so a machine shared with other work does not inflate
them; medians over repeats; prints a markdown table.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _old_env(commit: str):
    """The env class of ``src/onearm/env.py`` at ``commit``, as a module of its own."""
    text = subprocess.run(["git", "-C", str(ROOT), "show", f"{commit}:src/onearm/env.py"],
                          check=True, capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / "onearm_env_before.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location("onearm_env_before", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.OnearmCrawlerEnv


def _run_env(make, actions, episode: int) -> float:
    """CPU seconds to step ``actions`` through ``make()``, resetting every ``episode``."""
    env = make()
    t0 = time.process_time()
    for i, a in enumerate(actions):
        if i % episode == 0:
            env.reset(seed=i)
        env.step(a)
        if env.render_mode == "rgb_array_list":
            env.render()
    t = time.process_time() - t0
    env.close()
    return t


def main() -> None:
    import gymnasium as gym
    import mujoco

    import onearm  # noqa: F401  (registers the ids)
    from onearm.robots.sim.robot import SimRobot

    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--before", metavar="COMMIT", help="also time the env.py of this commit")
    args = ap.parse_args()
    if args.steps < 5 or args.repeats < 1:
        sys.exit("give --steps >= 5 and --repeats >= 1")
    actions = np.random.default_rng(0).uniform(-1, 1, (args.steps, 2)).astype(np.float32)
    n_render = max(1, args.steps // 5)
    rows = [("robot", "SimRobot.perform alone (no trace)", args.steps),
            ("v2", "onearm/Crawler-v2 (gymnasium.make)", args.steps),
            ("goal", "onearm/CrawlerGoal-v1 (gymnasium.make)", args.steps),
            ("render", "onearm/Crawler-v2, rgb_array_list 20 fps 320x240", n_render)]
    if args.before:
        old = _old_env(args.before)
        rows.insert(1, ("before", f"onearm/Crawler-v1 (env.py of {args.before})", args.steps))
    times: dict[str, list[float]] = {k: [] for k, _, _ in rows}
    for _ in range(args.repeats):
        robot = SimRobot(seed=0, trace=False)
        t0 = time.process_time()
        for a in actions:
            robot.perform((a + 1.0) * 90.0)
        times["robot"].append(time.process_time() - t0)
        if args.before:
            times["before"].append(_run_env(old, (actions + 1.0) / 2.0, 50))
        times["v2"].append(_run_env(lambda: gym.make("onearm/Crawler-v2"), actions, 50))
        times["goal"].append(_run_env(lambda: gym.make("onearm/CrawlerGoal-v1"), actions, 10))
        times["render"].append(_run_env(
            lambda: gym.make("onearm/Crawler-v2", render_mode="rgb_array_list"),
            actions[:n_render], 50))
    gl = os.environ.get("MUJOCO_GL") or "unset (matplotlib view without a display)"
    print(f"Machine: {platform.processor() or platform.machine()}, Python "
          f"{platform.python_version()}, MuJoCo {mujoco.__version__}, Gymnasium "
          f"{gym.__version__}, MUJOCO_GL {gl}; {args.steps} seeded random actions, median "
          f"of {args.repeats} repeats (CPU time)\n")
    print("| what | steps | CPU s | steps/s | x SimRobot.perform |")
    print("|---|---:|---:|---:|---:|")
    base = float(np.median(times["robot"])) / args.steps
    for key, name, n in rows:
        t = float(np.median(times[key]))
        print(f"| {name} | {n} | {t:.2f} | {n / t:.1f} | {t / n / base:.2f} |")


if __name__ == "__main__":
    main()
