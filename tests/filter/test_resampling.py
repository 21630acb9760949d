"""Resampling schemes: sizes, the Neff gate, the classes of classified resampling, determinism, and the
diversity (distinct ancestors) of classified against systematic resampling on the same weights."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.config import ResamplerConfig
from coopslam.filter.resampling import (
    ClassifiedResampler,
    SystematicResampler,
    make_resampler,
    neff,
    systematic_indices,
)

ALWAYS = ResamplerConfig(kind="classified", neff_gate=False)
CLASSIFIED = ClassifiedResampler(ALWAYS)


def weight_vector(rng: np.random.Generator, family: str, n: int) -> np.ndarray:
    """Normalized random weights of one family: Dirichlet(alpha), log-normal(sigma), or one peak."""
    kind, _, p = family.partition(":")
    if kind == "dirichlet":
        w = rng.dirichlet(np.full(n, float(p)))
    elif kind == "lognormal":
        w = np.exp(float(p) * rng.standard_normal(n))
    else:  # one particle N/2 times heavier than the others
        w = np.ones(n)
        w[rng.integers(n)] = n / 2
    return w / w.sum()


FAMILIES = ["dirichlet:0.1", "dirichlet:0.5", "dirichlet:1", "dirichlet:5", "lognormal:0.5", "lognormal:1",
            "lognormal:2", "peak"]


def test_neff():
    assert neff(np.full(8, 1 / 8)) == pytest.approx(8.0)
    assert neff(np.array([1.0, 0.0, 0.0])) == pytest.approx(1.0)
    assert neff(np.array([0.5, 0.5, 0.0, 0.0])) == pytest.approx(2.0)


@pytest.mark.parametrize("kind", ["systematic", "classified"])
@pytest.mark.parametrize("n", [1, 7, 30, 100])
def test_keeps_n_particles(kind, n):
    rng = np.random.default_rng(n)
    res = make_resampler(ResamplerConfig(kind=kind, neff_threshold=1.0, neff_gate=False))
    for family in FAMILIES:
        for _ in range(20):
            w = weight_vector(rng, family, n)
            parents = res.resample(w, rng)
            if parents is None:  # systematic at Neff == N (only uniform weights)
                assert kind == "systematic" and neff(w) >= n - 1e-9
                continue
            assert parents.shape == (n,) and parents.dtype == np.int64
            assert np.all(np.diff(parents) >= 0) and parents.min() >= 0 and parents.max() < n


def test_systematic_gate_and_copies():
    rng = np.random.default_rng(1)
    res = SystematicResampler(ResamplerConfig(kind="systematic", neff_threshold=0.5))
    n = 40
    for family in FAMILIES:
        for _ in range(50):
            w = weight_vector(rng, family, n)
            parents = res.resample(w, rng)
            if neff(w) >= 0.5 * n:
                assert parents is None
            else:
                # low variance: every particle gets floor(N w) or ceil(N w) copies
                cnt = np.bincount(parents, minlength=n)
                assert np.all(np.abs(cnt - n * w) < 1.0 + 1e-9)
    assert res.resample(np.full(n, 1 / n), rng) is None


def test_systematic_indices_follow_the_weights():
    w = np.array([0.0, 0.25, 0.0, 0.75])
    for seed in range(20):
        np.testing.assert_array_equal(np.bincount(systematic_indices(w, 8, np.random.default_rng(seed)), minlength=4),
                                      [0, 2, 0, 6])


def test_classified_drops_low_and_keeps_high():
    n = 50
    rng = np.random.default_rng(2)
    seen = 0
    for family in FAMILIES:
        for _ in range(60):
            w = weight_vector(rng, family, n)
            nw = n * w
            if not (nw >= ALWAYS.high).any():
                continue  # the fallback case is covered below
            seen += 1
            cnt = np.bincount(CLASSIFIED.resample(w, rng), minlength=n)
            assert cnt[nw < ALWAYS.low].sum() == 0, family
            high = nw >= ALWAYS.high
            assert np.all(cnt[high] >= np.floor(nw[high])), family
    assert seen > 300


def test_classified_high_particle_copies_are_about_nw():
    """A high particle gets floor(N*w) or ceil(N*w) copies, and more only when every medium particle is
    already kept (the dropped low weight must then go to the survivors)."""
    n = 100
    rng = np.random.default_rng(3)
    checked = 0
    for family in FAMILIES:
        for _ in range(50):
            w = weight_vector(rng, family, n)
            nw = n * w
            cnt = np.bincount(CLASSIFIED.resample(w, rng), minlength=n)
            high = nw >= ALWAYS.high
            medium = (nw >= ALWAYS.low) & ~high
            assert np.all(cnt[high] >= np.floor(nw[high])), family
            if np.all(cnt[medium] > 0):
                continue  # every medium already in: the survivors absorb the slots left (e.g. a single peak)
            checked += high.sum()
            assert np.all(cnt[high] <= np.ceil(nw[high])), (family, cnt[high], nw[high])
    assert checked > 50


def test_classified_never_keeps_a_low_particle():
    # N*w = 1.2, 1.2, 1.2 (medium) and 0.4 (low): in ~15 % of runs every medium particle loses its draw and
    # the refill must still not fall back to the low one (it did before 7eaa59c: 32 of 400 runs)
    w = np.array([0.3, 0.3, 0.3, 0.1])
    kept_low = sum(3 in CLASSIFIED.resample(w, np.random.default_rng(seed)) for seed in range(400))
    assert kept_low == 0, f"the low particle survived in {kept_low} of 400 runs"


def test_classified_medium_survival_grows_with_weight():
    # 16 medium particles with N*w from 0.5 to 1.0, 3 low ones, one heavy one: after the heavy copies
    # there are fewer slots than medium particles, so some must go; 2000 seeded runs
    n = 20
    nw = np.concatenate((np.linspace(0.5, 1.0, 16), np.full(3, 0.1)))
    nw = np.append(nw, n - nw.sum())
    w = nw / n
    runs = 2000
    alive = np.zeros(n)
    for seed in range(runs):
        alive += np.bincount(CLASSIFIED.resample(w, np.random.default_rng(seed)), minlength=n) > 0
    freq = alive[:16] / runs
    # the keep draw gives (N*w - low) / (high - low); the refill brings losers back in proportion to N*w
    # while slots last, so the final survival grows with the weight and is at least the keep probability
    want = (nw[:16] - ALWAYS.low) / (ALWAYS.high - ALWAYS.low)
    assert np.all(freq >= want - 4 * np.sqrt(0.25 / runs)), (freq, want)
    assert np.all(np.diff(freq) > -0.03) and freq[-1] - freq[0] > 0.2 and freq.min() < 0.95, freq
    assert alive[16:19].sum() == 0 and alive[19] == runs


def test_classified_neff_gate():
    n = 30
    flat = np.full(n, 1 / n)
    gated = ClassifiedResampler(ResamplerConfig(kind="classified", neff_gate=True, neff_threshold=0.5))
    assert gated.resample(flat, np.random.default_rng(0)) is None
    skewed = weight_vector(np.random.default_rng(0), "dirichlet:0.1", n)
    assert neff(skewed) < 0.5 * n and gated.resample(skewed, np.random.default_rng(0)) is not None
    for seed in range(20):  # without the gate it always resamples, even at Neff == N
        assert CLASSIFIED.resample(flat, np.random.default_rng(seed)).shape == (n,)


@pytest.mark.parametrize("kind", ["systematic", "classified"])
def test_deterministic_for_a_seeded_generator(kind):
    res = make_resampler(ResamplerConfig(kind=kind, neff_threshold=1.0, neff_gate=False))
    w = weight_vector(np.random.default_rng(9), "lognormal:1", 60)
    a = [res.resample(w, np.random.default_rng(4)) for _ in range(3)]
    for b in a[1:]:
        np.testing.assert_array_equal(a[0], b)
    others = [res.resample(w, np.random.default_rng(s)) for s in range(5, 15)]
    assert any(not np.array_equal(a[0], o) for o in others)


def test_diversity_classified_against_systematic():
    """Distinct ancestors on the same weights, 200 vectors per family at N = 30 and N = 100.

    Measured (seeded): classified keeps more distinct ancestors than systematic where the weights are
    mildly spread (Dirichlet(5), lognormal(0.5): 108 %, N=30 and 100), as many with one peak (100 %),
    and fewer where many particles have N*w < 0.5, which it drops by design (82-96 % for heavy-tailed
    weights). Systematic resampling keeps such particles with probability N*w.
    """
    lines, ratios = [], {}
    for n in (30, 100):
        rng = np.random.default_rng(n)
        for family in FAMILIES:
            cls, sys_ = [], []
            for _ in range(200):
                w = weight_vector(rng, family, n)
                cls.append(np.unique(CLASSIFIED.resample(w, rng)).size)
                sys_.append(np.unique(systematic_indices(w, n, rng)).size)
            cls, sys_ = np.array(cls), np.array(sys_)
            ratios[(n, family)] = cls.mean() / sys_.mean()
            lines.append(f"N={n} {family}: classified {cls.mean():.1f}, systematic {sys_.mean():.1f} "
                         f"({ratios[(n, family)]:.0%})")
    report = "; ".join(lines)
    print(report)
    for n in (30, 100):
        assert ratios[(n, "dirichlet:5")] > 1.03 and ratios[(n, "lognormal:0.5")] > 1.03, report
        assert abs(ratios[(n, "peak")] - 1.0) < 0.05, report
    assert min(ratios.values()) > 0.75, report
