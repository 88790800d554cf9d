"""The controller protocols.

A controller turns a measured state into joint torques. Two forms:

* scalar (`Controller`): ``reset()`` and ``get_control_output(x, t) -> u`` with ``x`` shape (4,) and ``u``
  shape (2,). The simulator runs one independent copy per rollout.
* batch (`BatchController`): ``reset_batch(n)`` and ``get_control_output_batch(x, t, index) -> u`` with ``x``
  shape (B, 4) and ``u`` shape (B, 2), for controllers that can act on many rollouts at once. ``index`` holds
  the rollout numbers (in ``0 .. n-1``) of the rows, so that a stateful controller updates only those rows.

A class may implement both; the simulator then uses the batch form. `BatchControllerBase` derives the scalar
form from the batch one.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = [
    "BatchController",
    "BatchControllerBase",
    "Controller",
    "is_batch_controller",
    "is_scalar_controller",
    "rowwise_gain",
    "wrap_angle_errors",
]


@runtime_checkable
class Controller(Protocol):
    """Scalar controller protocol (``x`` (4,) in [rad, rad, rad/s, rad/s] -> ``u`` (2,) in Nm)."""

    def reset(self) -> None:
        """Return to the state before the first call (called before every rollout)."""

    def get_control_output(self, x: np.ndarray, t: float) -> np.ndarray:
        """Torques ``u`` shape (2,) [Nm] for the measured state ``x`` shape (4,) at time ``t`` [s]."""
        ...


@runtime_checkable
class BatchController(Protocol):
    """Batch controller protocol."""

    def reset_batch(self, n: int) -> None:
        """Prepare the run state of ``n`` rollouts (called before every batch)."""

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        """Torques shape (B, 2) [Nm] for measured states ``x`` shape (B, 4) of the rollouts ``index`` (B,)."""
        ...


class BatchControllerBase:
    """Base class of batch controllers: the scalar protocol runs the batch one as a batch of one."""

    _ONE = np.zeros(1, dtype=int)
    #: The registered name it was built under (set by `workbench.registry.make`), or None.
    registered_as: str | None = None

    def __repr__(self) -> str:
        named = f" {self.registered_as!r}" if self.registered_as else ""
        return f"<{type(self).__name__}{named}>"

    def reset_batch(self, n: int) -> None:
        """Stateless by default."""

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def reset(self) -> None:
        """Reset the run state for a single rollout."""
        self.reset_batch(1)

    def get_control_output(self, x: np.ndarray, t: float) -> np.ndarray:
        """Torques (2,) for one state (4,), through the batch method."""
        return self.get_control_output_batch(np.asarray(x, dtype=float).reshape(1, 4), t, self._ONE)[0]


def is_batch_controller(controller: object) -> bool:
    """True when ``controller`` implements the batch protocol."""
    return callable(getattr(controller, "get_control_output_batch", None)) and callable(
        getattr(controller, "reset_batch", None)
    )


def is_scalar_controller(controller: object) -> bool:
    """True when ``controller`` implements the scalar protocol (``reset()`` and ``get_control_output(x, t)``)."""
    return callable(getattr(controller, "get_control_output", None)) and callable(getattr(controller, "reset", None))


def wrap_angle_errors(e: np.ndarray, angles: slice = slice(0, 2)) -> np.ndarray:
    """Wrap the angle errors ``e[..., angles]`` into [-pi, pi) in place (the rest unchanged); returns ``e``.

    ``e`` shape (..., 4), a difference of two states: the shortest angular distance for feedback on a reference.
    ``angles``: the angle components, the double pendulum's ``[q1, q2]`` by default (the cart-pole's ``theta``:
    ``slice(1, 2)``).
    """
    e[..., angles] = np.mod(e[..., angles] + np.pi, 2 * np.pi) - np.pi
    return e


def rowwise_gain(K: np.ndarray, e: np.ndarray) -> np.ndarray:
    """``K e`` for every row of ``e``: ``K`` (2, 4), ``e`` (B, 4) -> (B, 2).

    einsum instead of ``e @ K.T``: BLAS picks kernels by the batch size, which changes the last bits, and a
    rollout must give the same numbers alone and inside any batch.
    """
    return np.einsum("ji,bi->bj", K, e)
