"""Is the mean of 2 evaluation strokes the mean of 10? (bench/crawl_learning.py scores
each checkpoint's incumbent by the mean true value of ``--eval-strokes`` strokes made from
the robot's current pose; the definition is the next 10.)

    .venv/bin/python bench/eval_strokes.py --robots 10

For each robot (the benchmark's robots 20000...: variant, noise, start pose) and three
strokes (the servo box's corner, the local searchers' start, a random stroke in the upper
half of the box), 10 strokes from the current pose, the robot then put back; between the
strokes a random stroke moves the robot to a new pose. Prints the relative difference
|mean of the first 2 - mean of 10| / |mean of 10|.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "bench"))


def main(argv=None) -> int:
    import crawl_learning as cl
    from onearm.baselines.common import true_value

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=10)
    ap.add_argument("--strokes", type=int, default=10)
    ap.add_argument("--first", type=int, default=2)
    args = ap.parse_args(argv)
    diffs = []
    for rid in range(20000, 20000 + args.robots):
        r = cl.make_robot(rid)
        rng = np.random.default_rng(rid)
        for cmd in ([180.0, 180.0], [126.0, 144.0], list(rng.uniform(90, 180, 2))):
            st = r.get_state()
            v = [true_value(r.perform(cmd), 2.0) for _ in range(args.strokes)]
            r.set_state(st)
            diffs.append(abs(np.mean(v[:args.first]) - np.mean(v)) / max(abs(np.mean(v)), 1e-9))
            r.perform(rng.uniform(0, 180, 2))
        r.close()
    d = np.asarray(diffs)
    print(f"|mean of the first {args.first} - mean of {args.strokes}| / |mean of "
          f"{args.strokes}| over {len(d)} robot-strokes: median {np.median(d):.4f}, p90 "
          f"{np.percentile(d, 90):.4f}, max {d.max():.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
