"""``onearm reach``: the command line of reaching a point with the learned strokes."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from onearm.config import RunConfig
from onearm.errors import BadInput
from onearm.factory import make_robot, robot_meta
from onearm.reach import check_made_on, learned_stroke, reach


# -- CLI ----------------------------------------------------------------------------------
def add_commands(sub) -> dict:
    p = sub.add_parser("reach", help="reach a point with the learned crawl and turn strokes",
                       description="Reach a goal (x forward, y left, cm, from where the robot "
                       "stands) by repeating the stroke of a trained crawl run and, to steer, "
                       "of a trained turn run, closed loop on the IMU's estimates.")
    p.add_argument("--goal", nargs=2, type=float, metavar=("X", "Y"), required=True,
                   help="goal in cm: x forward, y to the left")
    p.add_argument("--crawl", metavar="DIR", required=True, help="a crawl run (onearm train --task crawl); its last network if it did not converge")
    p.add_argument("--turn", metavar="DIR", help="a turn run (onearm train --task turn), to steer")
    p.add_argument("--tolerance", type=float, default=3.0,
                   help="how near the goal counts as reached, by the IMU's estimate, cm "
                   "(default 3)")
    p.add_argument("--max-strokes", type=int, default=200,
                   help="give up after this many strokes (default 200)")
    p.add_argument("--robot", choices=["sim", "pi"], default="sim",
                   help="sim (MuJoCo, default) or pi (the real robot)")
    p.add_argument("--emulate", action="store_true", help="pi: emulated devices")
    p.add_argument("--robot-config", help="sim: the build (a shipped one's name or "
                   "FILE.toml); pi: the robot TOML. The runs must be made on the same robot")
    p.add_argument("--seed", type=int, default=0, help="sensor noise of sim/emulation")
    p.add_argument("--out", metavar="DIR", required=True, help="new directory for the records")
    return {"reach": _cmd}



def _cmd(args: argparse.Namespace) -> int:

    if not all(math.isfinite(v) for v in args.goal):
        raise BadInput(f"goal {args.goal} is invalid: give two finite numbers in cm")
    if not (math.isfinite(args.tolerance) and args.tolerance > 0):
        raise BadInput(f"tolerance {args.tolerance!r} is invalid: give a number of cm > 0")
    if args.max_strokes < 1:
        raise BadInput(f"max-strokes {args.max_strokes} is invalid: give a whole number >= 1")
    config = RunConfig(robot=args.robot, seed=args.seed, emulate=args.emulate,
                       robot_config=args.robot_config, task="crawl")
    for flag, run_dir, task in (("--crawl", args.crawl, "crawl"), ("--turn", args.turn, "turn")):
        warning = run_dir and check_made_on(run_dir, task, config, flag)
        if warning:
            print(f"onearm: {warning}", file=sys.stderr)
    robot = make_robot(config)
    try:
        crawl = learned_stroke(args.crawl, "crawl", robot)
        turn = learned_stroke(args.turn, "turn", robot) if args.turn else None
        for name, stroke, d in (("crawl", crawl, args.crawl), ("turn", turn, args.turn)):
            if stroke is not None and not stroke.converged:
                print(f"note: the {name} run {d} did not converge: its last network's stroke "
                      f"is used (go on training it with onearm train --resume {d} "
                      "--max-generations N)", file=sys.stderr)
        settings = {"robot": args.robot, "seed": args.seed, "crawl_run": args.crawl,
                    "turn_run": args.turn,
                    **robot_meta(config)}
        r = reach(robot, tuple(args.goal), args.tolerance, crawl, turn, Path(args.out),
                  args.max_strokes, settings)
    finally:
        robot.close()
    print(reach_line(r, args.tolerance, args.out))
    return 0 if r["status"] == "reached" else 3


def reach_line(r: dict, tolerance_cm: float, out) -> str:
    """The result of a reach in one line; the true distance, where the simulator knows it,
    is given as it is, beside the robot's own estimate that decided the end."""
    est, true = r["estimated_distance_cm"], r["true_distance_cm"]
    if r["status"] == "reached":
        head = (f"reached after {r['strokes']} strokes: {est:.1f} cm from the goal by the "
                f"robot's own estimate (tolerance {tolerance_cm:g} cm)")
    else:
        head = (f"{r['status'].replace('_', ' ')} after {r['strokes']} strokes: {r['why']} "
                f"({est:.1f} cm from the goal by the robot's own estimate)")
    if true is not None:
        head += f"; truly {true:.1f} cm from it"
        if r["status"] == "reached" and true > tolerance_cm:
            head += f", beyond {tolerance_cm:g} cm: the estimate drifted by {abs(true - est):.1f} cm"
    return head + f"; records in {out}"

