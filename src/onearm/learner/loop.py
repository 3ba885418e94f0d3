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
    Reach,
    TrustRegion,
    _explore,
    fit_outputs,
)
from onearm.learner.network import Network, load_network
from onearm.learner.optim import make_optimizer
from onearm.learner.runlog import RunLog, atomic_write
from onearm.robots.base import Outcome, Robot
from onearm.tasks.base import Task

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
    """``converged``, ``not_converged`` (max generations reached) or ``cannot_reach``
    (a physical task's robot cannot make the requested stroke: see ``best``)."""
    generations: int
    trials: int
    error: list[float]
    angles_deg: list[float]
    run_dir: Path
    network: Network | None = field(default=None, repr=False)
    best: dict[str, Any] | None = None
    """Physical tasks: the best measured stroke of the run (angles_deg, dx_cm, dy_cm,
    dheading_deg)."""

    def to_dict(self) -> dict[str, Any]:
        d = {"status": self.status, "generations": self.generations, "trials": self.trials,
             "error": self.error, "angles_deg": self.angles_deg,
             "onearm_version": __version__}
        if self.best is not None:
            d["best_stroke"] = _json_best(self.best)
        return d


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
        if last is not None and (last.get("converged") or last.get("cannot_reach")
                                 or info.completed >= config.max_generations):
            with log:  # killed after its last generation, before the end was written
                return _finish(log, last, _status(last))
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
    try:
        if log is None:
            if init is not None:
                _check_sizes(init, config, robot, init_source)
            log = RunLog.create(run_dir, config, columns_for(task))
            if init is not None:
                atomic_write(log.folder / INIT_NETWORK, init.to_json())
        with log:
            return _loop(config, amap, robot, task, log, state, start, progress)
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
    reach = Reach()
    trials = 0
    if state is not None:
        net.set_params(np.asarray(state["params"], dtype=float))
        opt.set_state(state["optimizer"])
        rng.bit_generator.state = state["rng"]
        robot.set_state(state["robot"])
        task.set_state(state["task"])
        trials, x = state["trials"], state["input"]
        if trust is not None:
            trust.set_state(state["trust"])
        reach.set_state(state.get("reach"))

    strokes: list[tuple[str, Outcome]] = []
    measured: list[dict[str, Any]] = []  # every stroke's command and measured motion

    def perform(y: np.ndarray, kind: str) -> Outcome:
        nonlocal trials
        trials += 1
        command = amap.denormalize(y)
        outcome = robot.perform(command)
        strokes.append((kind, outcome))
        measured.append({"kind": kind, "command_deg": _json_floats(command),
                         "measured": _json_floats([outcome.dx_cm, outcome.dy_cm,
                                                   outcome.dheading_deg])})
        reach.see(task, outcome)
        return outcome

    t0 = time.perf_counter()
    explore = lambda: _explore(config.explore_strokes, robot.n_servos, task,  # noqa: E731
                               lambda yp: perform(yp, "explore"), rng)
    if start == 1 and config.explore_strokes and not config.init_network:
        # the network starts from the best stroke found, fitted by backpropagation
        # (a given --init-network is the start instead)
        best, _ = explore()
        if best is not None:
            fit_outputs(net, x, best)
    for g in range(start, config.max_generations + 1):
        if g > 1:
            strokes.clear()  # generation 1 also records the first exploration strokes
            measured.clear()
        used = net.to_dict()
        y = net.forward(x)
        outcome = perform(y, "main")
        angles = np.asarray(outcome.angles_deg, dtype=float)
        err = task.error(outcome)
        loss = task.loss(err)
        converged = task.converged(err)
        lr = opt.schedule.lr(g)
        cannot = False
        if converged and config.confirm_strokes and getattr(task, "miss", None) is not None \
                and task.miss(outcome) is not None:
            # converged in truth: the same stroke again, each repeat within tolerance
            converged, _ = Reach.confirm(task, y, config.confirm_strokes,
                                         lambda yp: perform(yp, "confirm"), outcome)
            task.confirms = sum(m["kind"] == "confirm" for m in measured)
        if not converged and trust is not None and config.explore_strokes and trust.stalled(g):
            # stuck on a local optimum: explore again, start over from a better stroke
            best, best_loss = explore()
            if best is not None and best_loss < trust.best_loss - trust.margin:
                fit_outputs(net, x, best)
                trust.restart(best_loss, net, g)
            else:
                trust.last_improvement = g
                reach.restart_failed()
                cannot = reach.cannot_reach()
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
                  "cannot_reach": cannot, "best_stroke": _json_best(reach.best),
                  "error": _json_floats(err), "angles_deg": _json_floats(angles),
                  "strokes": [{"kind": k, "angles_deg": [float(a) for a in o.angles_deg],
                               "trace": o.trace} for k, o in strokes if o.trace is not None],
                  "measured": list(measured),
                  "after": {"params": net.get_params().tolist(), "optimizer": opt.get_state(),
                            "rng": rng.bit_generator.state, "robot": robot.get_state(),
                            "task": task.get_state(), "trials": trials, "input": x,
                            "trust": None if trust is None else trust.get_state(),
                            "reach": reach.get_state()}}
        log.append(row, record)
        if progress is not None:
            progress(g, config.max_generations, err, converged)
        if converged or cannot:
            return _finish(log, record, _status(record))
    return _finish(log, record, "not_converged")


def _status(record: dict[str, Any]) -> str:
    if record.get("converged"):
        return "converged"
    return "cannot_reach" if record.get("cannot_reach") else "not_converged"


def _finish(log: RunLog, record: dict[str, Any], status: str) -> Result:
    """End the run from its last generation's record: the trained network (if it
    converged) and result.json."""
    net = Network.from_dict(record["network"])
    if status == "converged":
        log.save_trained(net.to_json())
    result = Result(status, record["generation"], record["after"]["trials"], record["error"],
                    record["angles_deg"], log.folder, net, record.get("best_stroke"))
    log.write_result(result.to_dict())
    return result


def _json_best(best: dict[str, Any] | None) -> dict[str, Any] | None:
    """The best stroke for JSON: non-finite measurements as null."""
    if best is None:
        return None
    return {k: (_json_floats(v) if isinstance(v, list)
                else (float(v) if math.isfinite(v) else None)) for k, v in best.items()}


def _json_floats(values) -> list[float | None]:
    """Floats for JSON: NaN (no required value, an unmeasurable stroke) as null."""
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, dtype=float)]
