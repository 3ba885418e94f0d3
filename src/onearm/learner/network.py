"""The paper's feedforward network: 1 input, H sigmoid hidden neurons, sigmoid outputs.

Every neuron but the input sums its weighted inputs plus a bias and applies the binary
sigmoid (section 2.4). Weights and biases start uniform in [-1, 1] from the run's seeded
generator. ``backprop`` returns exact gradients, checked against finite differences in
the tests.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from onearm.errors import BadInput

FORMAT = "onearm-network/1"


def sigmoid(z: np.ndarray) -> np.ndarray:
    """Binary sigmoid 1 / (1 + e^-z), computed without overflow for large |z|."""
    z = np.asarray(z, dtype=float)
    out = np.empty_like(z)
    pos = z >= 0
    out[pos] = 1.0 / (1.0 + np.exp(-z[pos]))
    ez = np.exp(z[~pos])
    out[~pos] = ez / (1.0 + ez)
    return out


@dataclass
class Network:
    """A 3-layer network: ``w1`` (H, n_in), ``b1`` (H,), ``w2`` (n_out, H), ``b2`` (n_out,)."""

    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: np.ndarray

    @classmethod
    def random(cls, hidden: int, rng: np.random.Generator, n_in: int = 1, n_out: int = 2) -> "Network":
        """Weights and biases uniform in [-1, 1], drawn from ``rng`` in a fixed order."""
        if not isinstance(hidden, int) or hidden < 1:
            raise BadInput(f"hidden size {hidden!r} is invalid: give a whole number >= 1")
        w1 = rng.uniform(-1.0, 1.0, (hidden, n_in))
        b1 = rng.uniform(-1.0, 1.0, hidden)
        w2 = rng.uniform(-1.0, 1.0, (n_out, hidden))
        b2 = rng.uniform(-1.0, 1.0, n_out)
        return cls(w1, b1, w2, b2)

    @property
    def sizes(self) -> tuple[int, int, int]:
        return (self.w1.shape[1], self.w1.shape[0], self.w2.shape[0])

    # -- flat parameter vector, for optimizers -------------------------------------
    @property
    def n_params(self) -> int:
        return self.w1.size + self.b1.size + self.w2.size + self.b2.size

    def get_params(self) -> np.ndarray:
        """All parameters as one vector: w1, b1, w2, b2 (row-major)."""
        return np.concatenate([self.w1.ravel(), self.b1, self.w2.ravel(), self.b2])

    def set_params(self, theta: np.ndarray) -> None:
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.n_params,):
            raise ValueError(f"expected {self.n_params} parameters, got shape {theta.shape}")
        i = 0
        for name in ("w1", "b1", "w2", "b2"):
            arr = getattr(self, name)
            setattr(self, name, theta[i : i + arr.size].reshape(arr.shape).copy())
            i += arr.size

    # -- forward and backward -------------------------------------------------------
    def forward(self, x) -> np.ndarray:
        """Outputs in (0, 1) for input ``x`` (a scalar or a vector of n_in values)."""
        return self._forward(x)[1]

    def _forward(self, x) -> tuple[np.ndarray, np.ndarray]:
        x = np.atleast_1d(np.asarray(x, dtype=float))
        h = sigmoid(self.w1 @ x + self.b1)
        y = sigmoid(self.w2 @ h + self.b2)
        return h, y

    def backprop(self, x, grad_y) -> np.ndarray:
        """Gradient of a loss w.r.t. the flat parameters, given dLoss/dy at the outputs.

        Uses sigmoid'(z) = s (1 - s). Returns a vector laid out as :meth:`get_params`.
        """
        x = np.atleast_1d(np.asarray(x, dtype=float))
        h, y = self._forward(x)
        delta2 = np.asarray(grad_y, dtype=float) * y * (1.0 - y)
        delta1 = (self.w2.T @ delta2) * h * (1.0 - h)
        return np.concatenate([np.outer(delta1, x).ravel(), delta1, np.outer(delta2, h).ravel(), delta2])

    def jacobian(self, x) -> np.ndarray:
        """d y / d params, shape (n_out, n_params): used by Levenberg-Marquardt."""
        n_out = self.w2.shape[0]
        return np.stack([self.backprop(x, np.eye(n_out)[k]) for k in range(n_out)])

    # -- save and load ----------------------------------------------------------------
    def to_dict(self) -> dict:
        """Human-readable, exactly round-tripping form (floats written with repr)."""
        n_in, hidden, n_out = self.sizes
        return {
            "format": FORMAT,
            "sizes": [n_in, hidden, n_out],
            "activation": "sigmoid",
            "w1": self.w1.tolist(),
            "b1": self.b1.tolist(),
            "w2": self.w2.tolist(),
            "b2": self.b2.tolist(),
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1) + "\n"

    @classmethod
    def from_dict(cls, d, source: str = "network") -> "Network":
        """Build from :meth:`to_dict` output; every field is checked, errors name the fix."""
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise BadInput(f"{source}: not an onearm network (expected format {FORMAT!r}); "
                           "give a network.json written by onearm")
        sizes = d.get("sizes")
        if (not isinstance(sizes, list) or len(sizes) != 3
                or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 1 for s in sizes)):
            raise BadInput(f"{source}: 'sizes' must be three whole numbers >= 1, got {sizes!r}")
        n_in, hidden, n_out = sizes
        shapes = {"w1": (hidden, n_in), "b1": (hidden,), "w2": (n_out, hidden), "b2": (n_out,)}
        arrays = {}
        for name, shape in shapes.items():
            try:
                arr = np.array(d[name], dtype=float)
            except (KeyError, TypeError, ValueError):
                raise BadInput(f"{source}: field {name!r} is missing or not numbers; "
                               "re-save the network with onearm") from None
            if arr.shape != shape:
                raise BadInput(f"{source}: {name} has shape {arr.shape}, expected {shape} "
                               f"for sizes {sizes}; the file was edited or truncated")
            if not np.all(np.isfinite(arr)):
                raise BadInput(f"{source}: {name} holds NaN or infinity; the file is corrupt")
            arrays[name] = arr
        return cls(**arrays)

    @classmethod
    def from_json(cls, text: str, source: str = "network") -> "Network":
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise BadInput(f"{source}: not valid JSON ({exc.msg} at line {exc.lineno}); "
                           "the file is truncated or corrupt") from None
        return cls.from_dict(d, source)

    def copy(self) -> "Network":
        return Network(self.w1.copy(), self.b1.copy(), self.w2.copy(), self.b2.copy())


def load_network(path) -> Network:
    """Read and validate a network.json; errors name the file and what is wrong."""

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise BadInput(f"network file {str(p)!r} does not exist: check the path") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BadInput(f"network file {str(p)!r} cannot be read ({exc.__class__.__name__}): "
                       "give a network.json written by onearm") from None
    return Network.from_json(text, source=f"network file {str(p)!r}")
