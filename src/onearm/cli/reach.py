"""``onearm reach``: the command line of reaching a point with the learned strokes."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from onearm.config import RunConfig
from onearm.errors import BadInput
from onearm.factory import make_robot
from onearm.reach import learned_stroke, reach


# -- CLI ----------------------------------------------------------------------------------
def add_commands(sub) -> dict:
    p = sub.add_parser("reach", help="reach a point with the learned crawl and turn strokes",
                       description="Reach a goal (x forward, y left, cm, from where the robot "
                       "stands) by repeating the stroke of a trained crawl run and, to steer, "
                       "of a trained turn run, closed loop on the IMU's estimates.")
    p.add_argument("--goal", nargs=2, type=float, metavar=("X", "Y"), required=True,
                   help="goal in cm: x forward, y to the left")
    p.add_argument("--crawl", metavar="DIR", required=True, help="a converged crawl run")
    p.add_argument("--turn", metavar="DIR", help="a converged turn run (to steer)")
    p.add_argument("--tolerance", type=float, default=3.0, help="cm (default 3)")
    p.add_argument("--max-strokes", type=int, default=200)
    p.add_argument("--robot", choices=["sim", "pi"], default="sim")
    p.add_argument("--emulate", action="store_true", help="pi: emulated devices")
    p.add_argument("--robot-config", help="pi: the robot TOML")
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
    robot = make_robot(RunConfig(robot=args.robot, seed=args.seed, emulate=args.emulate,
                                 robot_config=args.robot_config, task="crawl"))
    try:
        crawl = learned_stroke(args.crawl, "crawl", robot)
        turn = learned_stroke(args.turn, "turn", robot) if args.turn else None
        settings = {"robot": args.robot, "seed": args.seed, "crawl_run": args.crawl,
                    "turn_run": args.turn}
        r = reach(robot, tuple(args.goal), args.tolerance, crawl, turn, Path(args.out),
                  args.max_strokes, settings)
    finally:
        robot.close()
    true = "" if r["true_distance_cm"] is None else f", truly {r['true_distance_cm']:.1f} cm"
    print(f"{r['status'].replace('_', ' ')} after {r['strokes']} strokes: {r['why']} "
          f"(estimated {r['estimated_distance_cm']:.1f} cm from the goal{true}); records in "
          f"{args.out}")
    return 0 if r["status"] == "reached" else 3

