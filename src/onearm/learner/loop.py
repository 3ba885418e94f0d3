"""The generation loop of section 2.3 and its flow chart. Returns records, prints nothing.

generation 1 -> input value (seeded, recorded) -> feedforward -> denormalize -> the robot
performs the stroke -> the task's error -> within tolerance on every output? save the
network and stop : dLoss/dy -> backpropagation -> optimizer step -> next generation.

Every generation reaches the disk (see :mod:`onearm.learner.runlog`) before the next one starts;
``train(..., resume=True)`` continues from the last completed generation and, with the
same seed, ends exactly as an uninterrupted run would.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from onearm import __version__
from onearm.config import RunConfig
from onearm.errors import BadInput
from onearm.factory import make_angle_map, make_robot, make_task
from onearm.learner.angles import AngleMap
from onearm.learner.explore import (
    TrustRegion,
    _explore,
    fit_outputs,
)
from onearm.learner.network import Network, load_network
from onearm.learner.optim import make_optimizer
from onearm.learner.runlog import RunLog, atomic_write
from onearm.robots.base import Outcome, Robot
from onearm.tasks.base import Task
from onearm.tasks.physical import MOTION_STREAK

#: Name of the copy of ``--init-network`` kept in the run directory.
INIT_NETWORK = "initial_network.json"

BASE_COLUMNS = ["generation", "servo1_deg", "servo2_deg"]
TAIL_COLUMNS = ["loss", "lr", "step_scale", "input", "trials", "command1_deg", "command2_deg",
                "time_s"]

#: progress(generation, max_generations, error, converged)
Progress = Callable[[int, int, np.ndarray, bool], None]


@dataclass
class Result:
    """How a run ended."""

    status: str
    """``converged`` or ``not_converged`` (max generations reached)."""
    generations: int
    trials: int
    error: list[float]
    angles_deg: list[float]
    run_dir: Path
    network: Network | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status, "generations": self.generations, "trials": self.trials,
                "error": self.error, "angles_deg": self.angles_deg,
                "onearm_version": __version__}


def columns_for(task: Task) -> list[str]:
    return BASE_COLUMNS + list(task.error_columns) + TAIL_COLUMNS + list(task.extra_columns)


def build(config: RunConfig) -> tuple[AngleMap, Robot, Task]:
    """The angle map, robot and task a config asks for."""

    robot = make_robot(config)
    try:
        amap = make_angle_map(config, robot)
        return amap, robot, make_task(config, amap, robot)
    except BaseException:
        robot.close()
        raise


def train(config: RunConfig, run_dir: str | Path, *, resume: bool = False,
          progress: Progress | None = None, parts: tuple[AngleMap, Robot, Task] | None = None
          ) -> Result:
    """Run (or resume) the generation loop, writing every generation to ``run_dir``.

    ``parts`` injects an (angle map, robot, task) triple; by default they are built from
    the config, and the robot is closed (at rest, released) however the loop ends.
    """
    run_dir = Path(run_dir)
    init: Network | None = None
    if resume:
        log, info = RunLog.resume(run_dir)
        config = info.config
        if log is None:  # already ended
            r = info.result
            return Result(r["status"], r["generations"], r["trials"], r["error"],
                          r["angles_deg"], run_dir)
        last = info.last
        if last is not None and (last.get("converged")
                                 or info.completed >= config.max_generations):
            with log:  # killed after its last generation, before the end was written
                return _finish(log, last, bool(last.get("converged")))
        state, start = info.state, info.completed + 1
    else:
        config.validate()
        log, state, start = None, None, 1
        init_source = config.init_network
        if config.init_network:
            init = load_network(config.init_network)
            config = dataclasses.replace(config, init_network=INIT_NETWORK)
    owned = parts is None
    amap, robot, task = build(config) if owned else parts
    existed = run_dir.exists()
    try:
        if log is None:
            if init is not None:
                _check_sizes(init, config, robot, init_source)
            log = RunLog.create(run_dir, config, columns_for(task))
            if init is not None:
                atomic_write(log.folder / INIT_NETWORK, init.to_json())
        with log:
            return _loop(config, amap, robot, task, log, state, start, progress)
    except Unreachable:
        if not resume:  # found at the start: the run never was, nothing is kept
            for p in [run_dir] if not existed else list(run_dir.iterdir()):
                shutil.rmtree(p) if p.is_dir() else p.unlink()
        raise
    finally:
        if owned:
            robot.close()


def _check_sizes(net: Network, config: RunConfig, robot: Robot, source: str) -> None:
    want = (1, config.hidden, robot.n_servos)
    if net.sizes != want:
        raise BadInput(f"network {source!r} has sizes {list(net.sizes)}, this run needs "
                       f"{list(want)}: give --hidden {net.sizes[1]} or another network")


def _loop(config: RunConfig, amap: AngleMap, robot: Robot, task: Task, log: RunLog,
          state: dict[str, Any] | None, start: int, progress: Progress | None) -> Result:
    rng = np.random.default_rng(config.seed)
    net = Network.random(config.hidden, rng, n_in=1, n_out=robot.n_servos)
    x = config.input_value if config.input_value is not None else float(rng.uniform(0.0, 1.0))
    if config.init_network:
        net = load_network(log.folder / config.init_network)
        _check_sizes(net, config, robot, config.init_network)
    opt = make_optimizer(config.optimizer, config.lr, config.schedule, config.decay,
                         config.step_every, momentum=config.momentum,
                         max_step=config.max_step)
    trust = TrustRegion(config.trust_margin) if config.trust_region else None
    trials = 0
    motion = config.input_mode == "motion"
    if motion:
        task.streak_needed = MOTION_STREAK
    if state is not None:
        net.set_params(np.asarray(state["params"], dtype=float))
        opt.set_state(state["optimizer"])
        rng.bit_generator.state = state["rng"]
        robot.set_state(state["robot"])
        task.set_state(state["task"])
        trials, x = state["trials"], state["input"]
        if trust is not None:
            trust.set_state(state["trust"])

    def request(x: float) -> None:  # the motion input mode: the input asks for a motion
        if motion:
            lo, hi = config.motion_range
            task.set_request(lo + (hi - lo) * x)

    request(x)

    strokes: list[tuple[str, Outcome]] = []

    def perform(y: np.ndarray, kind: str) -> Outcome:
        nonlocal trials
        trials += 1
        outcome = robot.perform(amap.denormalize(y))
        strokes.append((kind, outcome))
        return outcome

    t0 = time.perf_counter()
    explore = lambda: _explore(config.explore_strokes, robot.n_servos, task,  # noqa: E731
                               lambda yp: perform(yp, "explore"), rng)
    if start == 1 and config.explore_strokes and not config.init_network:
        # the network starts from the best stroke found, fitted by backpropagation
        # (a given --init-network is the start instead)
        best, _ = explore()
        if motion:
            _check_reach(config, task, [o for k, o in strokes if k == "explore"])
        if best is not None:
            fit_outputs(net, x, best)
    for g in range(start, config.max_generations + 1):
        if g > 1:
            strokes.clear()  # generation 1 also records the first exploration strokes
            if config.input_mode != "fixed":  # the flow chart: a new input every generation
                x = float(rng.uniform(0.0, 1.0))
                request(x)
        used = net.to_dict()
        y = net.forward(x)
        outcome = perform(y, "main")
        angles = np.asarray(outcome.angles_deg, dtype=float)
        err = task.error(outcome)
        loss = task.loss(err)
        converged = task.converged(err)
        lr = opt.schedule.lr(g)
        if not converged and trust is not None and config.explore_strokes and trust.stalled(g):
            # stuck on a local optimum: explore again, start over from a better stroke
            best, best_loss = explore()
            if best is not None and best_loss < trust.best_loss - trust.margin:
                fit_outputs(net, x, best)
                trust.restart(best_loss, net, g)
            else:
                trust.last_improvement = g
        elif not converged and (trust is None or trust.judge(loss, net, opt, g)):
            grad_y = task.output_gradient(y, outcome, err, lambda yp: perform(yp, "probe"), rng)
            opt.schedule.observe(loss)
            opt.step(net, x, grad_y, g)
            if not np.all(np.isfinite(net.get_params())):
                raise BadInput(f"learning rate {config.lr!r} made the network diverge at "
                               f"generation {g}: give a smaller --lr")
        command = amap.denormalize(y)
        row = {"generation": g, "servo1_deg": float(angles[0]), "servo2_deg": float(angles[1]),
               **{c: float(v) for c, v in zip(task.error_columns, err)},
               "loss": loss, "lr": lr, "step_scale": opt.scale, "input": float(x),
               "trials": trials,
               "command1_deg": float(command[0]), "command2_deg": float(command[1]),
               "time_s": time.perf_counter() - t0, **task.row(outcome)}
        record = {"generation": g, "network": used, "converged": converged,
                  "error": _json_floats(err), "angles_deg": _json_floats(angles),
                  "strokes": [{"kind": k, "angles_deg": [float(a) for a in o.angles_deg],
                               "trace": o.trace} for k, o in strokes if o.trace is not None],
                  "after": {"params": net.get_params().tolist(), "optimizer": opt.get_state(),
                            "rng": rng.bit_generator.state, "robot": robot.get_state(),
                            "task": task.get_state(), "trials": trials, "input": x,
                            "trust": None if trust is None else trust.get_state()}}
        log.append(row, record)
        if progress is not None:
            progress(g, config.max_generations, err, converged)
        if converged:
            return _finish(log, record, True)
    return _finish(log, record, False)


class Unreachable(BadInput):
    """The motion range asks for motions the exploration strokes come nowhere near."""


def _check_reach(config: RunConfig, task: Task, explored: list[Outcome]) -> None:
    """The motion input mode: refuse a range beyond what the exploration strokes made
    (measured), by more than their spread: a few strokes spread over the servo box rarely
    hit the best one (on the simulator, 16 reach 0.9 to 3.7 cm of its 4.6 by seed), so an
    unlucky exploration can refuse a range the robot could make: more ``--explore``
    strokes then help."""
    field = task.request_field
    m = [float(getattr(o, field)) for o in explored if math.isfinite(getattr(o, field))]
    if not m:
        return
    lo, hi = config.motion_range
    a, b = min(m), max(m)
    slack = b - a
    if lo < a - slack or hi > b + slack:
        unit = "cm" if field == "dx_cm" else "deg"
        flag = "--distance" if field == "dx_cm" else "--turn"
        raise Unreachable(f"motion range {lo:g}:{hi:g} {unit} is beyond what this robot's "
                          f"exploration strokes reached ({a:.1f} to {b:.1f} {unit}): give a "
                          f"range inside it, e.g. {flag} {max(lo, a):.1f}:{min(hi, b):.1f}")


def _finish(log: RunLog, record: dict[str, Any], converged: bool) -> Result:
    """End the run from its last generation's record: the trained network (if it
    converged) and result.json."""
    net = Network.from_dict(record["network"])
    if converged:
        log.save_trained(net.to_json())
    result = Result("converged" if converged else "not_converged", record["generation"],
                    record["after"]["trials"], record["error"], record["angles_deg"],
                    log.folder, net)
    log.write_result(result.to_dict())
    return result


def _json_floats(values) -> list[float | None]:
    """Floats for JSON: NaN (no required value, an unmeasurable stroke) as null."""
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, dtype=float)]
