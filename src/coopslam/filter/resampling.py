"""Resampling schemes behind one interface: ``resample(weights, rng) -> parents or None``.

``weights`` are normalized (sum 1), float64 (N,). The result is an int64 (N,) array of parent indices
(sorted), or None when the scheme decides not to resample.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..config import ResamplerConfig

__all__ = ["Resampler", "SystematicResampler", "ClassifiedResampler", "neff", "systematic_indices", "make_resampler"]


def neff(weights: np.ndarray) -> float:
    """Effective sample size 1 / sum(w^2) of normalized weights."""
    return float(1.0 / np.sum(np.square(weights)))


def systematic_indices(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Low-variance (systematic) resampling: n draws with one uniform offset, int64 (n,) sorted."""
    cum = np.cumsum(weights)
    cum[-1] = 1.0
    u = (rng.random() + np.arange(n)) / n
    return np.searchsorted(cum, u, side="right").astype(np.int64).clip(0, len(weights) - 1)


class Resampler(Protocol):
    def resample(self, weights: np.ndarray, rng: np.random.Generator) -> np.ndarray | None: ...


@dataclass(frozen=True)
class SystematicResampler:
    """GMapping's scheme: systematic resampling, only when Neff < neff_threshold * N."""

    config: ResamplerConfig

    def resample(self, weights: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
        n = len(weights)
        if neff(weights) >= self.config.neff_threshold * n:
            return None
        return systematic_indices(weights, n, rng)


@dataclass(frozen=True)
class ClassifiedResampler:
    """Classified resampling: particles are classed by N*w against the thresholds ``high`` and ``low``.

    - high (N*w >= high): kept and copied about N*w times (floor, plus one more with the fractional part
      as probability);
    - medium (low <= N*w < high): kept once with probability (N*w - low) / (high - low), which grows with w;
    - low (N*w < low): dropped.
    The set is then refilled to N, first with the medium particles that lost their draw (so the weight of
    the dropped particles goes to distinct particles, which keeps diversity), then among the survivors in
    proportion to how far their copies fall short of N*w; or cut to N, keeping the heaviest, if the
    copies overshoot. With ``neff_gate`` the scheme runs only
    when Neff < neff_threshold * N, like GMapping's.
    """

    config: ResamplerConfig

    def resample(self, weights: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
        c = self.config
        n = len(weights)
        if c.neff_gate and neff(weights) >= c.neff_threshold * n:
            return None
        nw = n * np.asarray(weights, dtype=np.float64)
        u = rng.random(n)
        copies = np.zeros(n, dtype=np.int64)
        high = nw >= c.high
        copies[high] = np.floor(nw[high]).astype(np.int64) + (u[high] < nw[high] - np.floor(nw[high]))
        medium = (nw >= c.low) & ~high
        copies[medium] = u[medium] < (nw[medium] - c.low) / (c.high - c.low)
        parents = np.repeat(np.arange(n), copies)
        if parents.size > n:
            order = np.argsort(-weights[parents], kind="stable")[:n]
            parents = parents[order]
        elif parents.size < n:
            parents = np.concatenate((parents, self._refill(nw, copies, high | medium, n - parents.size, rng)))
        return np.sort(parents)

    @staticmethod
    def _refill(nw: np.ndarray, copies: np.ndarray, eligible: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
        """k more particles, never a low-weight one. First the medium particles that lost their draw, each
        once, drawn without replacement in proportion to N*w (this is what keeps diversity: the slots of
        the dropped particles go to distinct medium ones, not to more copies of the heavy ones); then, if
        slots remain, systematic draws among the survivors in proportion to how far their copies fall
        short of N*w (or to N*w if none does)."""
        extra = np.zeros(0, dtype=np.int64)
        lost = np.flatnonzero(eligible & (copies == 0))
        if lost.size:
            take = min(k, lost.size)
            extra = rng.choice(lost, size=take, replace=False, p=nw[lost] / nw[lost].sum()).astype(np.int64)
            k -= take
        if k == 0:
            return extra
        kept = np.zeros_like(copies)
        kept[extra] = 1
        have = copies + kept
        survivors = np.flatnonzero(have > 0)
        if survivors.size == 0:  # no particle reaches `low` (only possible with low > 1): the heaviest
            survivors = np.array([int(np.argmax(nw))])
        need = np.maximum(nw[survivors] - have[survivors], 0.0)
        if need.sum() <= 0.0:
            need = nw[survivors]
        return np.concatenate((extra, survivors[systematic_indices(need / need.sum(), k, rng)]))


def make_resampler(config: ResamplerConfig) -> Resampler:
    if config.kind == "systematic":
        return SystematicResampler(config)
    return ClassifiedResampler(config)
