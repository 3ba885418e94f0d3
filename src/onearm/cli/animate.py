"""``onearm animate``: the command line of the stroke animations."""

from __future__ import annotations

from typing import Any

from onearm.errors import BadInput
from onearm.reports.animate import FPS, MAX_FRAMES, animate, stills


# -- the command -----------------------------------------------------------------------
def add_commands(sub) -> dict[str, Any]:
    """Register ``onearm animate``; returns {name: handler}."""
    p = sub.add_parser(
        "animate", help="replay the robot's motion from a run's records (GIF/MP4, stills)",
        description="Replay the robot's strokes from the run's records (networks.jsonl "
        "traces; generations.csv for the captions), nothing re-simulated: a side view and a "
        "top view per frame. Writes DIR/report/crawl.gif, or with --frames a PNG grid "
        "DIR/report/frames.png of the chosen generations (the paper shows 1, 20 and 56). "
        "Needs a run made with --robot sim or pi.")
    p.add_argument("run_dir", metavar="DIR", help="run directory")
    p.add_argument("--out", metavar="FILE",
                   help="output file: .gif or .mp4 (animation), .png (with --frames)")
    p.add_argument("--generations", metavar="LIST",
                   help="generations to animate: all (default), 1,20,56 or 1-10")
    p.add_argument("--frames", metavar="LIST", nargs="?", const="",
                   help="write still frames instead, one per generation: 1,20,56 "
                   "(alone: first, middle and last)")
    p.add_argument("--fps", type=float, default=FPS,
                   help=f"frames per second of the animation (default {FPS})")
    p.add_argument("--max-frames", type=int, default=MAX_FRAMES,
                   help=f"subsample the trace to at most this many frames (default {MAX_FRAMES})")
    p.add_argument("--probes", action="store_true",
                   help="also show the exploration and probe strokes (every stroke the robot made)")
    return {"animate": _cmd_animate}



def _cmd_animate(args) -> int:
    if args.frames is not None:
        if args.generations is not None:
            raise BadInput("give the generations of the stills with --frames LIST, not "
                           "--generations")
        w = stills(args.run_dir, args.frames or None, args.out, args.probes)
        print(f"{w.frames} still frame(s) written to {w.path} in {w.seconds:.1f} s")
        return 0
    w = animate(args.run_dir, args.out, args.generations, args.fps, args.probes,
                args.max_frames)
    print(f"{w.frames} frames written to {w.path} ({w.path.stat().st_size / 1e6:.2f} MB) "
          f"in {w.seconds:.1f} s")
    return 0

