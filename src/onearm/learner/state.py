"""The learner's state after a generation, as each networks.jsonl record's ``after`` holds
it: enough for a resumed run to go on exactly as an uninterrupted one would."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from onearm.errors import BadInput

#: The state's format. Version 1 is the format of every run recorded before the version
#: was kept, and is written without a ``version`` field; a later format writes its number.
STATE_VERSION = 1
#: The strategies' states in a record, in this order after the learner's own; ``trust``
#: is written as null by a run without a trust region.
STRATEGY_KEYS = ("trust", "reach", "line", "pinned", "root")
ALWAYS = ("trust",)


@dataclass
class LearnerState:
    """After a generation: the network's parameters, the optimizer's, the generator's, the
    robot's and the task's states, the strokes made, the input, and each strategy's
    typed state (by its ``key``)."""

    params: list[float]
    optimizer: dict[str, Any]
    rng: dict[str, Any]
    robot: dict[str, Any]
    task: dict[str, Any]
    trials: int
    input: float
    strategies: dict[str, Any] = field(default_factory=dict)
    version: int = STATE_VERSION

    def to_record(self) -> dict[str, Any]:
        """The JSON-able ``after`` of a record."""
        d: dict[str, Any] = {"params": self.params, "optimizer": self.optimizer,
                             "rng": self.rng, "robot": self.robot, "task": self.task,
                             "trials": self.trials, "input": self.input}
        for key in STRATEGY_KEYS:
            s = self.strategies.get(key)
            if s is not None:
                d[key] = s.to_json()
            elif key in ALWAYS:
                d[key] = None
        if self.version != 1:
            d["version"] = self.version
        return d

    @classmethod
    def from_record(cls, d: dict[str, Any], kinds: dict[str, Any]) -> "LearnerState":
        """A record's ``after`` read back; ``kinds`` maps a strategy's key to its state
        class (its ``from_json``). An unknown version is a one-line error."""
        version = d.get("version", 1)
        if version != STATE_VERSION:
            raise BadInput(f"the run's records hold learner state version {version!r}, this "
                           f"onearm reads version {STATE_VERSION}: resume it with the onearm "
                           "that made it, or start a new run")
        strategies = {k: kinds[k].from_json(d[k]) for k in kinds if d.get(k) is not None}
        return cls(d["params"], d["optimizer"], d["rng"], d["robot"], d["task"],
                   d["trials"], d["input"], strategies, version)
