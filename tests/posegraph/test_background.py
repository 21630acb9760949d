"""The back end on its own thread gives the plain back end's answers: the same poses and loops at the
end, and a live pose corrected as the plain back end had it ``lag`` nodes back."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.posegraph.background import BackgroundBackend
from coopslam.posegraph.backend import Backend
from coopslam.se2 import relative
from tests.posegraph.test_backend import _config, _drifted, _laps, scans  # noqa: F401 (a fixture)


def _feed(backend, scans, chain):
    """Every node fed in turn; returns the live pose of each node's pose after it was added."""
    live = []
    for k in range(len(chain)):
        backend.add_node(scans[k], chain[: k + 1])
        live.append(backend.correct(chain[k]))
    return np.array(live)


@pytest.mark.parametrize("lag", [0, 2])
def test_the_thread_gives_the_plain_back_ends_result(scans, lag):  # noqa: F811
    chain = _drifted(_laps())
    plain = Backend(_config())
    _feed(plain, scans, chain)
    ref = plain.finish(chain)
    threaded = BackgroundBackend(_config(), lag=lag)
    _feed(threaded, scans, chain)
    got = threaded.finish(chain)
    np.testing.assert_array_equal(got.poses, ref.poses)
    assert [(lp.a, lp.b) for lp in got.loops] == [(lp.a, lp.b) for lp in ref.loops] and ref.loops
    counts = lambda r: {k: v for k, v in r.report["loops"].items() if k != "search_seconds"}  # noqa: E731
    assert counts(got) == counts(ref)
    assert threaded.busy_seconds > 0


def test_the_live_pose_is_the_plain_back_ends_of_lag_nodes_back(scans):  # noqa: F811
    chain = _drifted(_laps())
    lag = 2
    live = _feed(BackgroundBackend(_config(), lag=lag), scans, chain)
    plain = Backend(_config())
    corrected = 0
    for k in range(len(chain)):
        plain.add_node(scans[k], chain[: k + 1])
        n = k + lag  # the node whose live pose this state of the plain back end corrects
        if n < len(chain):
            np.testing.assert_allclose(live[n], plain.correct(chain[n]), rtol=0, atol=1e-9)
            corrected += bool(np.abs(live[n] - chain[n]).max() > 1e-3)
    assert corrected > 0  # some live poses were moved by a solution


def test_what_the_worker_raises_reaches_the_caller(scans, monkeypatch):  # noqa: F811
    chain = _drifted(_laps())
    be = BackgroundBackend(_config(), lag=2)

    def boom(self, scan, chain):
        raise RuntimeError("boom")

    monkeypatch.setattr(Backend, "add_node", boom)
    be.add_node(scans[0], chain[:1])  # still in flight: the caller goes on
    with pytest.raises(RuntimeError, match="boom"):
        for k in range(1, 4):
            be.add_node(scans[k], chain[: k + 1])


def test_the_solved_chain_is_the_plain_back_ends_of_lag_nodes_back_and_given_once(scans):  # noqa: F811
    chain = _drifted(_laps())
    lag = 2
    threaded = BackgroundBackend(_config(), lag=lag)
    plain = Backend(_config())
    given = 0
    for k in range(len(chain)):
        threaded.add_node(scans[k], chain[: k + 1])
        if k >= lag:
            plain.add_node(scans[k - lag], chain[: k - lag + 1])
        solved = threaded.solved_chain(chain[: k + 1])
        if solved is None:
            continue
        given += 1
        assert threaded.solved_chain(chain[: k + 1]) is None  # one solution is given once
        want = np.array([plain.estimate(i) for i in range(k - lag + 1)])
        np.testing.assert_allclose(solved[: k - lag + 1], want, rtol=0, atol=1e-9)
        # the nodes after that solution's are carried on by the chain's own steps
        np.testing.assert_allclose(relative(solved[-lag - 1], solved[-1]), relative(chain[k - lag], chain[k]), atol=1e-9)
        # once the filter goes on from it, the live pose in that frame is left where it is
        threaded.moved_to(solved)
        np.testing.assert_allclose(threaded.correct(solved[-1]), solved[-1], atol=1e-9)
        break
    assert given == 1
