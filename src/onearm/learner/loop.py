"""The generation loop of section 2.3 and its flow chart. Returns records, prints nothing.

generation 1 -> input value (seeded, recorded) -> feedforward -> denormalize -> the robot
performs the stroke -> the task's error -> within tolerance on every output? save the
network and stop : dLoss/dy -> backpropagation -> optimizer step -> next generation.

:func:`generation` is that chart; what the learner does beyond it (exploration, the goal
checks, the line search, the trust region, confirmation, saturation, a new input each
generation, the emulated Pi's replay) are the strategies of
:mod:`onearm.learner.strategies`, chosen from the config by :func:`strategies_for`.

Every generation reaches the disk (see :mod:`onearm.records`) before the next one starts; ``train(..., resume=True)`` continues from the last completed generation and, with
the same seed, ends exactly as an uninterrupted run would.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from onearm import __version__
from onearm.angles import AngleMap
from onearm.config import RunConfig, load_json_config
from onearm.errors import BadInput
from onearm.factory import build, check_robot, robot_meta, unrecorded_build as _unrecorded
from onearm.learner.network import Network, load_network
from onearm.learner.optim import make_optimizer
from onearm.learner.state import LearnerState
from onearm.learner.strategies.base import Generation, Run, Strategy, json_floats
from onearm.learner.strategies.best_stroke import BestStroke
from onearm.learner.strategies.confirm import Confirmation
from onearm.learner.strategies.explore import Exploration
from onearm.learner.strategies.goal import GoalCheck, RangeCheck, Unreachable
from onearm.learner.strategies.line_search import LineSearchStrategy
from onearm.learner.strategies.new_input import NewInput
from onearm.learner.strategies.replay import Replay
from onearm.learner.strategies.root_search import RootSearchStrategy
from onearm.learner.strategies.saturation import Saturation, saturated
from onearm.learner.strategies.trust_region import TrustRegionStrategy
from onearm.records import RunLog, atomic_write, columns_of, snapshot_every
from onearm.robots.base import Outcome, Robot
from onearm.tasks.base import Task

__all__ = ["EXTENDABLE", "INIT_NETWORK", "Result", "Unreachable", "build", "columns_for",
           "generation", "replays", "strategies_for", "train", "unrecorded_build"]

logger = logging.getLogger(__name__)

#: Name of the copy of ``--init-network`` kept in the run directory.
INIT_NETWORK = "initial_network.json"

#: progress(generation, max_generations, error, converged)
Progress = Callable[[int, int, np.ndarray, bool], None]
Parts = tuple[AngleMap, Robot, Task]


def generation(run: Run, g: int, record: Callable[[Generation], None]) -> Generation:
    """Generation ``g``, as the paper's flow chart draws it, ending with ``record(gen)``;
    the strategies' hooks are where the learner does more (see
    :class:`~onearm.learner.strategies.base.Strategy`)."""
    for s in run.strategies:
        s.before(run, g)  # a new input, if one is drawn every generation
    gen = Generation(g, run.x, run.net.to_dict())
    gen.y = run.net.forward(run.x)  # feedforward: the outputs, in (0, 1)
    gen.outcome = run.stroke(gen.y, "main")  # the angles; the robot's stroke
    gen.error = run.task.error(gen.outcome)  # the error
    gen.loss = run.task.loss(gen.outcome)
    run.task.advance(gen.outcome, gen.error)
    gen.converged = run.task.converged(gen.error)  # converged?
    gen.lr = run.opt.schedule.lr(g)
    for s in run.strategies:
        s.judge(run, gen)  # saturation counted; a converged stroke confirmed
    # unconverged: the update, unless a strategy makes it (line search, trust region)
    if not gen.converged and not any(s.update(run, gen) for s in run.strategies):
        grad_y = run.task.output_gradient(gen.y, gen.outcome, gen.error, run.trial("probe"),
                                          run.rng)  # the gradient dLoss/dy
        run.opt.schedule.observe(gen.loss)
        run.opt.step(run.net, run.x, grad_y, g)  # backpropagation and the step
        if not np.all(np.isfinite(run.net.get_params())):
            raise BadInput(f"learning rate {run.opt.schedule.lr0!r} made the network "
                           f"diverge at generation {g}: give a smaller --lr")
    record(gen)  # the record
    return gen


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
    reason: str = ""
    """Why it ended: ``converged``, ``max_generations``, ``saturated`` (see
    ``RunConfig.saturation_patience``) or ``cannot_reach``."""
    best: dict[str, Any] | None = None
    """Physical tasks: the best measured stroke of the run (angles_deg, dx_cm, dy_cm,
    dheading_deg)."""
    why: str = ""
    """``cannot_reach``: the learner's reason, when it has one beyond the best stroke
    (the root search: a line whose quantity jumps across the request)."""

    def to_dict(self) -> dict[str, Any]:
        d = {"status": self.status, "converged": self.status == "converged",
             "reason": self.reason, "generations": self.generations, "trials": self.trials,
             "error": self.error, "angles_deg": self.angles_deg,
             "network": "network.json", "onearm_version": __version__}
        if self.best is not None:
            d["best_stroke"] = _json_best(self.best)
        if self.why:
            d["why"] = self.why
        return d


def columns_for(task: Task) -> list[str]:
    return columns_of(task.error_columns, task.extra_columns)


def train(config: RunConfig | None, run_dir: str | Path, *, resume: bool = False,
          progress: Progress | None = None, parts: Parts | None = None,
          extend: dict[str, Any] | None = None, robot_config: str | None = None) -> Result:
    """Run (or resume) the generation loop, writing every generation to ``run_dir``.

    ``parts`` injects an (angle map, robot, task) triple; by default they are built from
    the config (:func:`onearm.factory.build`), and the robot is closed (at rest, released)
    however the loop ends. ``extend`` (with ``resume``) changes the saved run's
    ``max_generations`` and/or ``tolerance``: the run, ended or not, goes on exactly as
    if it had been started with them (see :func:`_kept`).

    A sim run's config.json records the robot it was made on (its build and the values
    its robot config set: :func:`onearm.robots.sim.params.robot_record`; an emulated Pi
    run's, the default build its devices run on); a resume on
    another robot is refused before anything is written. ``robot_config`` (with
    ``resume``, a sim run) names the robot config the run was made on, for a run that
    does not record it (made before records did) or whose file moved: it must give the
    recorded robot, and config.json then saves it.
    """
    run_dir = Path(run_dir)
    if resume:
        return _resume(run_dir, progress, parts, extend, robot_config)
    config.validate()
    init, init_text, init_source = None, None, config.init_network
    if config.init_network:
        init = load_network(config.init_network)
        init_text = Path(config.init_network).read_text(encoding="utf-8")
        config = dataclasses.replace(config, init_network=INIT_NETWORK)
    with _built(config, parts) as (amap, robot, task):
        if init is not None:
            _check_sizes(init, config, robot, init_source)
        log = RunLog.create(run_dir, config, columns_for(task),
                            robot_meta(config))
        if init is not None:
            atomic_write(log.folder / INIT_NETWORK, init_text)
        with log:
            try:
                return _loop(config, (amap, robot, task), log, None, 1, progress)
            except Unreachable:
                log.discard()  # no generation was made: leave nothing behind
                raise


def _resume(run_dir: Path, progress: Progress | None, parts: Parts | None,
            extend: dict[str, Any] | None, robot_config: str | None = None) -> Result:
    log, info = RunLog.resume(run_dir, lambda path: _same_robot(path, robot_config),
                              reopen=bool(extend))
    if log is None:  # already ended
        r = info.result
        return Result(r["status"], r["generations"], r["trials"], r["error"],
                      r["angles_deg"], run_dir, reason=r.get("reason", ""),
                      best=r.get("best_stroke"), why=r.get("why", ""))
    with log:
        if robot_config is not None:  # checked: the run's robot, now saved by this name
            log.save_config(info.config, robot_meta(info.config))
        config = _extended(info.config, extend) if extend else info.config
        last = info.last
        logger.info("resuming %s after generation %d of at most %d", run_dir, info.completed,
                    config.max_generations)
        if not extend and last is not None and (last.get("converged") or last.get("cannot_reach")
                                                or info.completed >= config.max_generations
                                                or saturated(config.saturation_patience,
                                                             last["after"])):
            # killed after its last generation, before the end was written
            return _finish(log, last, _status(last), _reason(config, last))
        with _built(config, parts) as built:
            if extend:
                n, ended = _kept(config, built[2], info)
                if n < info.completed - 1 or config.max_generations < info.completed:
                    raise BadInput(f"with {_changes(extend)} the run would have ended at "
                                   f"generation {n if ended is not None else n + 1} of its "
                                   f"{info.completed}: resume does not drop recorded "
                                   "generations; start a new run with these settings")
                info = log.restart(config, info.records[:n])
                if ended is not None:
                    return _finish(log, info.last, "converged" if ended else _status(info.last),
                                   "converged" if ended else _reason(config, info.last))
            records = info.records if replays(config) and info.state is not None else None
            return _loop(config, built, log, info.state, info.completed + 1, progress, records)


@contextlib.contextmanager
def _built(config: RunConfig, parts: Parts | None) -> Iterator[Parts]:
    """The given parts, or those the config asks for, their robot closed at the end."""
    if parts is not None:
        yield parts
        return
    amap, robot, task = build(config)
    try:
        yield amap, robot, task
    finally:
        robot.close()


def _same_robot(path: Path, robot_config: str | None) -> RunConfig:
    """The run's config (read from config.json at ``path``), its robot config replaced by
    ``robot_config`` if given; BadInput if the run is a sim run made on another robot than
    that robot config gives now (nothing has been written)."""
    config = load_json_config(path)
    if robot_config is not None:
        if config.robot != "sim":
            raise BadInput(f"--robot-config on --resume names the robot config of a sim run; "
                           f"{str(path.parent)!r} is a {config.robot} run, which resumes with "
                           "its saved one: give no --robot-config")
        config = dataclasses.replace(config, robot_config=robot_config).validate()
    check_robot(json.loads(path.read_text(encoding="utf-8")), config,
                f"--resume {path.parent}", robot_config is not None)
    return config


def unrecorded_build(run_dir: str | Path) -> str | None:
    """The warning for resuming the sim run in ``run_dir`` whose config.json does not
    record the build it was made on, when that may be another than it resolves to now
    (:func:`onearm.factory.unrecorded_build`); None otherwise."""
    path = Path(run_dir) / "config.json"
    return _unrecorded(json.loads(path.read_text(encoding="utf-8")), load_json_config(path),
                       f"--resume {run_dir}")


#: Settings ``--resume`` may change: they decide only when the run ends.
EXTENDABLE = ("max_generations", "tolerance")


def _extended(config: RunConfig, extend: dict[str, Any]) -> RunConfig:
    unknown = sorted(set(extend) - set(EXTENDABLE))
    if unknown:
        raise BadInput(f"--resume cannot change {unknown[0]}: only --max-generations and "
                       "--tolerance (when the run ends) may change; start a new run")
    if "tolerance" in extend and config.task == "crawl" and config.required_dx_cm is None:
        raise BadInput("--tolerance cannot change on resume of a --distance max run (it "
                       "decides each generation's patience): start a new run")
    return dataclasses.replace(config, **extend).validate()


def _changes(extend: dict[str, Any]) -> str:
    return " and ".join(f"--{k.replace('_', '-')} {v:g}" for k, v in extend.items())


def _kept(config: RunConfig, task: Task, info) -> tuple[int, bool | None]:
    """How many recorded generations a run started with ``config`` would have made the
    same way, and how it ends there: (n, True/False) if it ends at generation n
    (converged or at max_generations), (n, None) if it goes on at generation n + 1.

    The records hold, for each generation, the error and the learner's state after it;
    with the same tolerance the recorded ``converged`` flags decide; with another one a
    copy of the task judges each recorded stroke again, and the first generation whose
    verdict changes is made again from the state before it (its update, and on physical
    robots its gradient probes, depended on the old verdict)."""
    records = info.records
    same = config.tolerance == info.config.tolerance
    judge = copy.deepcopy(task)
    for k, rec in enumerate(records[:config.max_generations], start=1):
        recorded = bool(rec.get("converged"))
        verdict = recorded
        if not same:
            err = np.array([np.nan if e is None else e for e in rec["error"]], dtype=float)
            judge.advance(_recorded_outcome(rec), err)
            verdict = judge.converged(err)
        if verdict != recorded:
            return k - 1, None
        if verdict:
            return k, True
        if saturated(config.saturation_patience, rec["after"]) or rec.get("cannot_reach"):
            return k, False
    n = min(len(records), config.max_generations)
    return n, (False if n == config.max_generations else None)


def _recorded_outcome(rec: dict[str, Any]) -> Outcome:
    """A record's generation stroke: the angles reached and the motion measured."""
    main = [m["measured"] for m in rec.get("measured", []) if m["kind"] == "main"]
    motion = [math.nan if v is None else float(v) for v in (main[-1] if main else [None] * 3)]
    return Outcome(np.asarray(rec["angles_deg"], dtype=float), *motion)


def replays(config: RunConfig) -> bool:
    """Whether a resumed run rebuilds its robot's world by making its recorded strokes
    again (:class:`~onearm.learner.strategies.replay.Replay`): the emulated Pi."""
    return config.robot == "pi" and config.emulate


def _check_sizes(net: Network, config: RunConfig, robot: Robot, source: str) -> None:
    want = (1, config.hidden, robot.n_servos)
    if net.sizes != want:
        raise BadInput(f"network {source!r} has sizes {list(net.sizes)}, this run needs "
                       f"{list(want)}: give --hidden {net.sizes[1]} or another network")


def strategies_for(config: RunConfig, task: Task,
                   replay: list[dict[str, Any]] | None = None) -> list[Strategy]:
    """The strategies a config asks for, in the order their hooks are called."""
    line = config.line_search and config.task == "crawl" and config.required_dx_cm is None
    motion = config.input_mode == "motion"
    root = root_searches(config)
    best = BestStroke()
    out: list[Strategy] = [] if replay is None else [Replay(replay)]
    if config.input_mode != "fixed":
        out.append(NewInput(tuple(config.motion_range) if motion else None))
    if root:
        out.append(RootSearchStrategy(bool(config.init_network), bool(config.confirm_strokes)))
    elif config.explore_strokes and not config.init_network:
        out.append(Exploration(config.explore_strokes))
        if motion:
            out.append(RangeCheck(task.request_field, *config.motion_range))
        elif config.task == "crawl" and config.required_dx_cm is not None:
            out.append(GoalCheck("--distance", config.required_dx_cm, config.tolerance))
        elif config.task == "turn":
            out.append(GoalCheck("--turn", config.turn_deg, config.tolerance))
    if line:
        out.append(LineSearchStrategy(config.line_step))
    if config.saturation_patience:
        out.append(Saturation())
    if config.confirm_strokes:
        out.append(Confirmation(config.confirm_strokes))
    if config.trust_region and not line and not root:
        out.append(TrustRegionStrategy(config.trust_margin, config.explore_strokes, best))
    return out + [best]


def root_searches(config: RunConfig) -> bool:
    """Whether a run searches its stroke by the root search (``--root-search`` with a
    fixed input: a crawl with a fixed distance, or a turn beyond its tolerance of no turn,
    which strokes that barely move the robot make, below the search's lines), instead of
    exploring and stepping."""
    if not (config.root_search and config.input_mode == "fixed"):
        return False
    if config.task == "crawl":
        return config.required_dx_cm is not None
    return config.task == "turn" and abs(config.turn_deg) > config.tolerance


def _start(config: RunConfig, parts: Parts, log: RunLog, state: dict[str, Any] | None,
           replay: list[dict[str, Any]] | None) -> Run:
    """The run at its start: a seeded network, input and optimizer, its strategies; with
    ``state``, where the records left it."""
    amap, robot, task = parts
    rng = np.random.default_rng(config.seed)
    net = Network.random(config.hidden, rng, n_in=1, n_out=robot.n_servos)
    x = config.input_value if config.input_value is not None else float(rng.uniform(0.0, 1.0))
    if config.init_network:
        net = load_network(log.folder / config.init_network)
        _check_sizes(net, config, robot, config.init_network)
    opt = make_optimizer(config.optimizer, config.lr, config.schedule, config.decay,
                         config.step_every, momentum=config.momentum,
                         max_step=config.max_step)
    run = Run(amap, robot, task, net, opt, rng, x, strategies=strategies_for(config, task, replay))
    if state is not None:
        s = LearnerState.from_record(state, {k.key: k.State for k in run.strategies if k.key})
        net.set_params(np.asarray(s.params, dtype=float))
        opt.set_state(s.optimizer)
        rng.bit_generator.state = s.rng
        robot.set_state(s.robot)
        task.set_state(s.task)
        run.trials, run.x = s.trials, s.input
        for k in run.strategies:
            if k.key:
                k.restore(s.strategies.get(k.key))
    return run


def _loop(config: RunConfig, parts: Parts, log: RunLog, state: dict[str, Any] | None,
          start: int, progress: Progress | None,
          replay: list[dict[str, Any]] | None = None) -> Result:
    run = _start(config, parts, log, state, replay)
    t0 = time.perf_counter()
    for s in run.strategies:
        s.start(run, state is None)
    every = snapshot_every(run.net.n_params)
    records: list[dict[str, Any]] = []

    def record(gen: Generation) -> None:
        row, rec = _record(run, gen, t0)
        log.append(row, rec, full=gen.g == 1 or gen.g % every == 0, keep_state=every > 1)
        records[:] = [rec]
        run.strokes.clear()
        run.measured.clear()

    for g in range(start, config.max_generations + 1):
        gen = generation(run, g, record)
        if progress is not None:
            progress(g, config.max_generations, gen.error, gen.converged)
        last = records[0]
        if gen.converged or gen.cannot_reach or saturated(config.saturation_patience,
                                                          last["after"]):
            return _finish(log, last, _status(last), _reason(config, last))
    last = records[0]
    if any(s.end(run) for s in run.strategies):  # the line search: its best stroke
        last = {**last, "network": run.net.to_dict()}
    return _finish(log, last, "not_converged", "max_generations")


def _record(run: Run, gen: Generation, t0: float) -> tuple[dict[str, Any], dict[str, Any]]:
    """Generation ``gen``'s generations.csv row and networks.jsonl record."""
    task, err = run.task, gen.error
    angles = np.asarray(gen.outcome.angles_deg, dtype=float)
    command = run.amap.denormalize(gen.y)
    row = {"generation": gen.g, "servo1_deg": float(angles[0]), "servo2_deg": float(angles[1]),
           **{c: float(v) for c, v in zip(task.error_columns, err)},
           "loss": gen.loss, "lr": gen.lr, "step_scale": run.opt.scale, "input": float(gen.x),
           "trials": run.trials,
           "command1_deg": float(command[0]), "command2_deg": float(command[1]),
           "time_s": time.perf_counter() - t0, **task.row(gen.outcome, run.counts())}
    state = LearnerState(run.net.get_params().tolist(), run.opt.get_state(),
                         run.rng.bit_generator.state, run.robot.get_state(), task.get_state(),
                         run.trials, run.x,
                         {s.key: s.state() for s in run.strategies if s.key})
    best = next(s for s in run.strategies if isinstance(s, BestStroke)).best
    record = {"generation": gen.g, "network": gen.network, "converged": gen.converged,
              "cannot_reach": gen.cannot_reach, "best_stroke": _json_best(best),
              "error": json_floats(err), "angles_deg": json_floats(angles),
              "strokes": [{"kind": k, "angles_deg": [float(a) for a in o.angles_deg],
                           "trace": o.trace} for k, o in run.strokes if o.trace is not None],
              "measured": list(run.measured), "after": state.to_record()}
    if gen.why:
        record["why"] = gen.why
    return row, record


def _status(record: dict[str, Any]) -> str:
    """How a run ended at ``record``: converged, cannot_reach or not_converged."""
    if record.get("converged"):
        return "converged"
    return "cannot_reach" if record.get("cannot_reach") else "not_converged"


def _reason(config: RunConfig, record: dict[str, Any]) -> str:
    """Why a run ended at ``record``: converged, cannot_reach, saturated or max_generations."""
    if record.get("converged"):
        return "converged"
    if record.get("cannot_reach"):
        return "cannot_reach"
    return ("saturated" if saturated(config.saturation_patience, record["after"])
            else "max_generations")


def _finish(log: RunLog, record: dict[str, Any], status: str, reason: str) -> Result:
    """End the run from its last generation's record: network.json (the network that made
    that generation, marked converged or not) and result.json."""
    net = Network.from_dict(record["network"])
    converged = status == "converged"
    log.save_trained(json.dumps({**net.to_dict(), "converged": converged,
                                 "generation": record["generation"]}, indent=1) + "\n")
    result = Result(status, record["generation"], record["after"]["trials"], record["error"],
                    record["angles_deg"], log.folder, net, reason, record.get("best_stroke"),
                    record.get("why", ""))
    log.write_result(result.to_dict())
    return result


def _json_best(best: dict[str, Any] | None) -> dict[str, Any] | None:
    """The best stroke for JSON: non-finite measurements as null."""
    if best is None:
        return None
    return {k: (json_floats(v) if isinstance(v, list)
                else (float(v) if math.isfinite(v) else None)) for k, v in best.items()}


