"""Optimizers and learning-rate schedules for the generation loop.

``gd`` is the paper's plain gradient descent, theta <- theta - lr * dLoss/dtheta, and the
default. The paper's conclusion asks for a dynamic learning rate ("larger at first and
then decreasing it gradually"): see :data:`SCHEDULES`. Faster options: ``momentum``
(Nesterov), ``adam``, and ``lm`` (Levenberg-Marquardt in output space: the parameter step
of least norm that moves the outputs by ``-lr * dLoss/dy``, damped by ``damping``).

Every optimizer updates a :class:`~onearm.learner.network.Network` in place with
``step(net, x, grad_y, generation)`` and checkpoints with ``get_state``/``set_state`` so a
resumed run equals an uninterrupted one.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from onearm.errors import BadInput
from onearm.learner.network import Network

#: Adam's defaults (Kingma and Ba, 2015): decay of the first and second moment estimates
#: and the denominator's epsilon. The batched engine (:mod:`onearm.studies.batched`)
#: imports these.
ADAM_BETA1, ADAM_BETA2, ADAM_EPS = 0.9, 0.999, 1e-8
#: Bold driver: the learning rate's factor after a generation whose loss fell / rose.
BOLD_UP, BOLD_DOWN = 1.1, 0.5
#: Step schedule: the learning rate's factor every ``step_every`` generations.
STEP_FACTOR = 0.5

# -- learning-rate schedules -------------------------------------------------------------
class Schedule:
    """Learning rate for generation g (1-based). ``observe(loss)`` feeds adaptive ones."""

    name = "constant"

    def __init__(self, lr: float, decay: float = 0.0, step_every: int = 50):
        self.lr0 = lr
        self.decay = decay
        self.step_every = step_every

    def lr(self, generation: int) -> float:
        return self.lr0

    def observe(self, loss: float) -> None:
        pass

    def get_state(self) -> dict[str, Any]:
        return {}

    def set_state(self, state: dict[str, Any]) -> None:
        pass


class ExponentialSchedule(Schedule):
    """lr0 * (1 - decay)^(g-1): large first, then smaller (``decay`` per generation)."""

    name = "exp"

    def lr(self, generation: int) -> float:
        return self.lr0 * (1.0 - self.decay) ** (generation - 1)


class StepSchedule(Schedule):
    """lr0 halved every ``step_every`` generations."""

    name = "step"

    def lr(self, generation: int) -> float:
        return self.lr0 * STEP_FACTOR ** ((generation - 1) // self.step_every)


class InverseSchedule(Schedule):
    """lr0 / (1 + decay * (g-1))."""

    name = "inverse"

    def lr(self, generation: int) -> float:
        return self.lr0 / (1.0 + self.decay * (generation - 1))


class BoldDriverSchedule(Schedule):
    """Adaptive: x1.1 after a generation whose loss fell, x0.5 after one whose loss rose."""

    name = "bold"

    def __init__(self, lr: float, decay: float = 0.0, step_every: int = 50):
        super().__init__(lr, decay, step_every)
        self.current = lr
        self.last_loss: float | None = None

    def lr(self, generation: int) -> float:
        return self.current

    def observe(self, loss: float) -> None:
        if self.last_loss is not None:
            self.current *= BOLD_UP if loss < self.last_loss else BOLD_DOWN
        self.last_loss = loss

    def get_state(self) -> dict[str, Any]:
        return {"current": self.current, "last_loss": self.last_loss}

    def set_state(self, state: dict[str, Any]) -> None:
        self.current = state["current"]
        self.last_loss = state["last_loss"]


SCHEDULES = {c.name: c for c in (Schedule, ExponentialSchedule, StepSchedule, InverseSchedule,
                                  BoldDriverSchedule)}


# -- optimizers ----------------------------------------------------------------------------
class GradientDescent:
    """The paper's rule: theta <- theta - lr * grad."""

    name = "gd"

    def __init__(self, schedule: Schedule, **_):
        self.schedule = schedule
        self.scale = 1.0  # trust-region factor on the step (see learn.TrustRegion)

    def lr(self, generation: int) -> float:
        return self.scale * self.schedule.lr(generation)

    def step(self, net: Network, x, grad_y: np.ndarray, generation: int) -> None:
        net.set_params(net.get_params() - self.lr(generation) * net.backprop(x, grad_y))

    def get_state(self) -> dict[str, Any]:
        return {"schedule": self.schedule.get_state(), "scale": self.scale}

    def set_state(self, state: dict[str, Any]) -> None:
        self.schedule.set_state(state["schedule"])
        self.scale = state.get("scale", 1.0)


class Momentum(GradientDescent):
    """Nesterov momentum (in the Sutskever form): v <- mu v - lr g(theta + mu v)."""

    name = "momentum"

    def __init__(self, schedule: Schedule, momentum: float = 0.9, **_):
        super().__init__(schedule)
        self.mu = momentum
        self.v: np.ndarray | None = None

    def step(self, net, x, grad_y, generation) -> None:
        # The look-ahead gradient would need a second trial on a real robot; use the
        # equivalent reformulation that only needs the gradient at the current point.
        theta = net.get_params()
        g = net.backprop(x, grad_y)
        lr = self.lr(generation)
        v_prev = np.zeros_like(theta) if self.v is None else self.v
        self.v = self.mu * v_prev - lr * g
        net.set_params(theta - self.mu * v_prev + (1.0 + self.mu) * self.v)

    def get_state(self):
        return {**super().get_state(), "v": None if self.v is None else self.v.tolist()}

    def set_state(self, state):
        super().set_state(state)
        self.v = None if state["v"] is None else np.asarray(state["v"], dtype=float)


class Adam(GradientDescent):
    """Adam (Kingma and Ba, 2015) with bias correction."""

    name = "adam"

    def __init__(self, schedule: Schedule, beta1: float = ADAM_BETA1,
                 beta2: float = ADAM_BETA2, eps: float = ADAM_EPS, **_):
        super().__init__(schedule)
        self.beta1, self.beta2, self.eps = beta1, beta2, eps
        self.m: np.ndarray | None = None
        self.s: np.ndarray | None = None
        self.t = 0

    def step(self, net, x, grad_y, generation) -> None:
        theta = net.get_params()
        g = net.backprop(x, grad_y)
        if self.m is None:
            self.m, self.s = np.zeros_like(theta), np.zeros_like(theta)
        self.t += 1
        self.m = self.beta1 * self.m + (1 - self.beta1) * g
        self.s = self.beta2 * self.s + (1 - self.beta2) * g * g
        m_hat = self.m / (1 - self.beta1 ** self.t)
        s_hat = self.s / (1 - self.beta2 ** self.t)
        net.set_params(theta - self.lr(generation) * m_hat / (np.sqrt(s_hat) + self.eps))

    def get_state(self):
        return {**super().get_state(), "t": self.t,
                "m": None if self.m is None else self.m.tolist(),
                "s": None if self.s is None else self.s.tolist()}

    def set_state(self, state):
        super().set_state(state)
        self.t = state["t"]
        self.m = None if state["m"] is None else np.asarray(state["m"], dtype=float)
        self.s = None if state["s"] is None else np.asarray(state["s"], dtype=float)


class LevenbergMarquardt(GradientDescent):
    """Output-space Levenberg-Marquardt: the least-norm parameter step that moves the
    outputs by ``dy = -lr * dLoss/dy``, i.e. ``dtheta = J^T (J J^T + damping I)^-1 dy``
    with J = dy/dtheta. For the target-angles task with lr = 1 this is the Gauss-Newton
    step. The per-output step is capped at ``max_step`` (network units) so a saturated
    sigmoid cannot throw the parameters far.
    """

    name = "lm"

    def __init__(self, schedule: Schedule, damping: float = 1e-3, max_step: float = 0.25, **_):
        super().__init__(schedule)
        self.damping = damping
        self.max_step = max_step

    def step(self, net, x, grad_y, generation) -> None:
        dy = -self.schedule.lr(generation) * np.asarray(grad_y, dtype=float)
        cap = self.scale * self.max_step
        dy = np.clip(dy, -cap, cap)
        jac = net.jacobian(x)
        a = jac @ jac.T + self.damping * np.eye(len(dy))
        net.set_params(net.get_params() + jac.T @ np.linalg.solve(a, dy))


OPTIMIZERS = {c.name: c for c in (GradientDescent, Momentum, Adam, LevenbergMarquardt)}


def make_optimizer(name: str, lr: float, schedule: str = "constant", decay: float = 0.0,
                   step_every: int = 50, **options) -> GradientDescent:
    """Build an optimizer by name with the named learning-rate schedule."""
    if name not in OPTIMIZERS:
        raise BadInput(f"optimizer {name!r} is unknown: use one of {', '.join(OPTIMIZERS)}")
    if schedule not in SCHEDULES:
        raise BadInput(f"schedule {schedule!r} is unknown: use one of {', '.join(SCHEDULES)}")
    if not (isinstance(lr, (int, float)) and math.isfinite(lr) and lr > 0):
        raise BadInput(f"learning rate {lr!r} is invalid: give a number > 0, e.g. --lr 0.8")
    return OPTIMIZERS[name](SCHEDULES[schedule](float(lr), decay, step_every), **options)
