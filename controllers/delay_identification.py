"""A delay predictor that identifies the measurement delay online, from the controller's own commands.

`DelayPredictor` makes up for a delay fixed when it is built. `DelayIdentifyingPredictor` keeps one hypothesis
per delay ``d = 0 .. max_steps`` (steps of ``dt``) and scores each by how well it explains the measurements it
is given: under hypothesis ``d``, the step from the previous measurement to the current one was driven by the
command sent ``d + 1`` steps ago, so its residual is

    r_d = z_t - f(z_(t-1), u_(t-1-d))  ~=  r_0 - B (u_(t-1-d) - u_(t-1)),   B = df/du at (z_(t-1), u_(t-1)),

(one RK4 step ``f`` of the controller's nominal model, linear in the torque over a 2 ms step), computed for
every hypothesis from a single model evaluation. Each hypothesis accumulates its squared velocity residuals
(optionally forgotten, ``window``) over the first ``identify_for`` seconds of a rollout, the swing-up's start,
where the commands are the controller's own and large. The predictor moves from its current delay to the
best-scoring one when the current score exceeds ``ratio`` times the best (and the best by more than ``floor``).
A relative test: measurement noise and model errors that every hypothesis shares do not make it switch; a
noise-free delayed measurement, which the true hypothesis explains to rounding, makes it switch within a few
steps of the first torque.

After ``identify_for`` the delay is held: a delay is a property of the set-up, and later a torque pulse on the
plant, which the model does not know of, can look like a shifted command (measured: identifying over the whole
run, 7 of 50 perturbed pendubot runs switched to delays of 9-20 steps). The inner estimator estimates the state
``d + lead`` steps back and the model rolls it forward over the last ``d + lead`` commands, as a
`DelayPredictor` of ``d + lead`` steps does (``lead``: a fixed lead beyond the identified delay).

It is told nothing about the plant: only the measurements and its own commands, like every estimator of
`workbench.controllers.estimation`.
"""

from __future__ import annotations

import numpy as np

from workbench.controllers.estimation import Estimator, ModelStep, _wrap_angles
from workbench.models.double_pendulum.parameters import DoublePendulumParameters
from workbench.models.errors import ConfigError

__all__ = ["DelayIdentifyingPredictor"]


class DelayIdentifyingPredictor:
    """Identify the measurement delay among ``0 .. max_steps`` steps and make up for it (module docstring).

    Parameters
    ----------
    inner : Estimator
        Estimates the delayed state (told the command of ``d`` steps ago, ``d`` the current hypothesis).
    params : DoublePendulumParameters
        The controller's nominal model (residuals and the roll forward).
    max_steps : int
        Largest delay considered [steps of ``dt``], >= 1.
    initial_steps : int
        The delay hypothesis held until the measurements favour another, in ``[0, max_steps]``.
    lead : int
        Steps predicted beyond the identified delay, >= 0 (the commands of the last ``lead`` steps standing in
        for those not sent yet): the predictor rolls its estimate ``delay + lead`` steps, as a `DelayPredictor`
        of ``delay + lead`` steps would. A fixed predictor of 2 steps, which is what ``tvlqr-robust`` chose at
        no delay, is ``lead=2`` with the delay identified as 0.
    identify_for : float
        Time from the rollout's start [s] during which the delay is identified, > 0 (``inf``: always).
    window : float
        Per-step forgetting factor of the hypotheses' scores, in (0, 1] (1: none, the delay being constant).
    ratio : float
        The current hypothesis is replaced when its score exceeds ``ratio`` times the best one's, > 1.
    floor : float
        ... and the best one's by more than ``floor`` [(rad/s)^2], >= 0 (rounding never decides).
    dt : float
        Time between two measurements [s].
    """

    def __init__(
        self,
        inner: Estimator,
        params: DoublePendulumParameters,
        max_steps: int = 20,
        *,
        initial_steps: int = 0,
        lead: int = 0,
        identify_for: float = 0.3,
        window: float = 1.0,
        ratio: float = 3.0,
        floor: float = 1e-9,
        dt: float = 0.002,
    ) -> None:
        if int(max_steps) != max_steps or max_steps < 1:
            raise ConfigError(f"max_steps must be an integer >= 1, got {max_steps!r}")
        if int(initial_steps) != initial_steps or not 0 <= initial_steps <= max_steps:
            raise ConfigError(f"initial_steps must be an integer in [0, {max_steps}], got {initial_steps!r}")
        if int(lead) != lead or lead < 0:
            raise ConfigError(f"lead must be an integer >= 0, got {lead!r}")
        if not (identify_for > 0 and 0.0 < window <= 1.0 and ratio > 1.0 and floor >= 0.0):
            raise ConfigError(f"need identify_for > 0, 0 < window <= 1, ratio > 1, floor >= 0; got {identify_for}, "
                              f"{window}, {ratio}, {floor}")  # fmt: skip
        self.inner, self.max_steps, self.initial_steps = inner, int(max_steps), int(initial_steps)
        self.lead, self.identify_for = int(lead), float(identify_for)
        self.window, self.ratio, self.floor = float(window), float(ratio), float(floor)
        self._step = ModelStep(params, dt, wrt="u")
        self.reset_batch(1)

    def reset_batch(self, n: int) -> None:
        self.inner.reset_batch(n)
        self._commands = np.zeros((n, self._depth, 2))  # u_(t-depth) .. u_(t-1), oldest first; zeros before t0
        self._z_prev = np.zeros((n, 4))
        self._started = np.zeros(n, dtype=bool)
        self.scores = np.zeros((n, self.max_steps + 1))
        #: The delay [steps] each rollout assumes now.
        self.delay = np.full(n, self.initial_steps, dtype=int)

    @property
    def _depth(self) -> int:
        """Commands kept: the identification looks ``max_steps + 1`` back, the roll ``max_steps + lead``."""
        return self.max_steps + self.lead + 1

    def _identify(self, z: np.ndarray, rows: np.ndarray) -> None:
        """Score every hypothesis on the step ``z_prev -> z`` of ``rows`` and switch where the data say so."""
        commands = self._commands[rows]
        last = commands[:, -1]
        xn, B = self._step(self._z_prev[rows], last)
        r0 = _wrap_angles(z - xn)
        # u_(t-1-d) - u_(t-1) for d = 0 .. max_steps: the command of d + 1 steps ago is commands[:, -1 - d]
        du = commands[:, ::-1][:, : self.max_steps + 1] - last[:, None]
        residual = r0[:, None, :] - np.einsum("bij,bkj->bki", B, du)
        increment = np.sum(residual[..., 2:] ** 2, axis=-1)
        increment = np.where(np.isfinite(increment), increment, 0.0)
        scores = self.window * self.scores[rows] + increment
        self.scores[rows] = scores
        best = np.argmin(scores, axis=1)
        current = self.delay[rows]
        s_best = scores[np.arange(rows.size), best]
        s_cur = scores[np.arange(rows.size), current]
        switch = (s_cur > self.ratio * s_best) & (s_cur - s_best > self.floor)
        self.delay[rows[switch]] = best[switch]

    def estimate(self, z: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        z = np.asarray(z, dtype=float)
        index = np.asarray(index)
        go = self._started[index]
        if go.any() and t < self.identify_for:
            self._identify(z[go], index[go])
        self._z_prev[index] = z
        self._started[index] = True
        estimate = self.inner.estimate(z, t, index)
        return self._roll_forward(estimate, index)

    def _roll_forward(self, estimate: np.ndarray, index: np.ndarray) -> np.ndarray:
        """The inner estimates (of ``d + lead`` steps back) rolled over each row's last ``d + lead`` commands."""
        delay = self.delay[index] + self.lead
        commands = self._commands[index]
        depth = self._depth
        x = estimate.copy()
        for k in range(int(delay.max(initial=0))):
            active = np.flatnonzero(delay > k)
            u = commands[active, depth - delay[active] + k]
            x[active] = self._step(x[active], u)[0]
        lost = ~np.isfinite(x).all(axis=1)
        if lost.any():  # the model ran away from a state no arm reaches: keep the inner estimate there
            x[lost] = estimate[lost]
        return x

    def record(self, u: np.ndarray, index: np.ndarray) -> None:
        index = np.asarray(index)
        commands = np.concatenate([self._commands[index][:, 1:], np.asarray(u, dtype=float)[:, None]], axis=1)
        self._commands[index] = commands
        # the inner estimate is of d + lead steps back: its next prediction is driven by the command of then
        assumed = self.delay[index] + self.lead
        self.inner.record(commands[np.arange(index.size), self._depth - 1 - assumed], index)
