"""Gaussian torque-perturbation profiles of the robustness protocol (spec 2.4)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workbench.errors import ConfigError, DataFormatError

__all__ = ["PerturbationProfile", "load_profiles", "random_profile", "save_profiles"]


@dataclass(frozen=True, kw_only=True)
class PerturbationProfile:
    """Sum of Gaussian pulses per joint: ``p_j(t) = sum_i a_ji exp(-(t - mu_ji)^2 / (2 sigma_ji^2))``.

    Attributes
    ----------
    mu : ndarray, shape (2, n)
        Pulse centres [s]; row j = pulses on joint j.
    sigma : ndarray, shape (2, n)
        Pulse widths [s], > 0.
    amplitude : ndarray, shape (2, n)
        Pulse amplitudes [Nm].
    """

    mu: np.ndarray
    sigma: np.ndarray
    amplitude: np.ndarray

    def __post_init__(self) -> None:
        arrays = [np.array(getattr(self, k), dtype=float) for k in ("mu", "sigma", "amplitude")]
        if arrays[0].ndim != 2 or arrays[0].shape[0] != 2 or any(a.shape != arrays[0].shape for a in arrays):
            raise DataFormatError(f"mu, sigma and amplitude must share a shape (2, n), got {[a.shape for a in arrays]}")
        if not all(np.isfinite(a).all() for a in arrays) or not (arrays[1] > 0).all():
            raise DataFormatError("perturbation profile values must be finite, with sigma > 0")
        for name, arr in zip(("mu", "sigma", "amplitude"), arrays, strict=True):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def signal(self, t: np.ndarray) -> np.ndarray:
        """Perturbation torques on a time grid ``t`` shape (K,) [s] -> shape (2, K) [Nm]."""
        t = np.asarray(t, dtype=float)
        pulses = self.amplitude[..., None] * np.exp(
            -((t[None, None, :] - self.mu[..., None]) ** 2) / (2.0 * self.sigma[..., None] ** 2)
        )
        return pulses.sum(axis=1)


def random_profile(
    rng: np.random.Generator,
    *,
    t_max: float = 10.0,
    n_per_joint: int = 3,
    min_t_dist: float = 1.0,
    sigma_range: tuple[float, float] = (0.05, 0.1),
    amplitude_range: tuple[float, float] = (0.5, 5.0),
) -> PerturbationProfile:
    """Draw a profile as the reference generator does (spec 2.4), from ``rng`` instead of the global state.

    Centres are spaced at least ``min_t_dist`` apart, shuffled over the joints; widths uniform in
    ``sigma_range``; amplitudes with a uniform magnitude in ``amplitude_range`` and a random sign.
    """
    n = 2 * n_per_joint
    wiggle = (t_max - (n + 1) * min_t_dist) / n
    if wiggle < 0:
        raise ConfigError(f"{n} pulses {min_t_dist} s apart do not fit in {t_max} s")
    centres = np.empty(n)
    previous = 0.0
    for i in range(n):
        previous = previous + min_t_dist + rng.random() * wiggle
        centres[i] = previous
    rng.shuffle(centres)
    sig_lo, sig_hi = sigma_range
    amp_lo, amp_hi = amplitude_range
    sigma = sig_lo + rng.random((2, n_per_joint)) * (sig_hi - sig_lo)
    amplitude = rng.uniform(-(amp_hi - amp_lo), amp_hi - amp_lo, size=(2, n_per_joint))
    amplitude = amplitude + amp_lo * np.sign(amplitude)
    return PerturbationProfile(mu=centres.reshape(2, n_per_joint), sigma=sigma, amplitude=amplitude)


def load_profiles(path: str | os.PathLike[str]) -> list[PerturbationProfile]:
    """Read profiles from JSON with arrays ``mu``, ``sigma``, ``amplitude`` of shape (n, 2, k).

    The object may also be nested under a ``"perturbation"`` key (as in the published per-run results).
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise DataFormatError(f"{path}: cannot read perturbation profiles ({exc})") from exc
    if isinstance(data, dict) and "perturbation" in data and "mu" not in data:
        data = data["perturbation"]
    if not isinstance(data, dict) or not {"mu", "sigma", "amplitude"} <= data.keys():
        raise DataFormatError(f"{path}: expected an object with arrays 'mu', 'sigma' and 'amplitude'")
    arrays = [np.asarray(data[k], dtype=float) for k in ("mu", "sigma", "amplitude")]
    if arrays[0].ndim != 3 or any(a.shape != arrays[0].shape for a in arrays):
        raise DataFormatError(f"{path}: mu, sigma, amplitude must share a shape (n, 2, k), got "
                              f"{[a.shape for a in arrays]}")  # fmt: skip
    try:
        return [PerturbationProfile(mu=m, sigma=s, amplitude=a) for m, s, a in zip(*arrays, strict=True)]
    except DataFormatError as exc:
        raise DataFormatError(f"{path}: {exc}") from exc


def save_profiles(profiles: list[PerturbationProfile], path: str | os.PathLike[str]) -> None:
    """Write profiles in the format `load_profiles` reads."""
    data = {k: [getattr(p, k).tolist() for p in profiles] for k in ("mu", "sigma", "amplitude")}
    Path(path).write_text(json.dumps(data))
