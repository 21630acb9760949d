"""The streaming Mapper: scans in one at a time, a map at any time, the batch run's result at the end."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam import Mapper, pipeline, preset
from coopslam.datasets.base import open_dataset
from coopslam.errors import InputError
from coopslam.se2 import relative

EXAMPLE = pipeline.example_log()
CFG = preset("improved").updated({"filter": {"particles": 6}})


def _scans(cfg=CFG):
    return list(open_dataset(EXAMPLE, pipeline.dataset_options(cfg)))


def test_streaming_gives_the_batch_result():
    scans = _scans()
    mapper = Mapper(CFG, name="example")
    live = np.array([mapper.add_scan(s) for s in scans])
    assert mapper.scans_added == len(scans)
    mid = mapper.map()
    assert np.isfinite(mid.occupancy).any()
    result = mapper.finish()
    batch = pipeline.build_map(open_dataset(EXAMPLE, pipeline.dataset_options(CFG)), CFG)
    np.testing.assert_array_equal(result.trajectory.poses, batch.trajectory.poses)
    np.testing.assert_array_equal(np.nan_to_num(result.map.occupancy, nan=-1), np.nan_to_num(batch.map.occupancy, nan=-1))
    # the live estimate is the pose known then: near the final trajectory, not equal to it
    d = relative(result.trajectory.poses, live)
    assert np.hypot(d[:, 0], d[:, 1]).max() < 0.5


def test_map_while_mapping_grows():
    scans = _scans()
    mapper = Mapper(CFG)
    for s in scans[:40]:
        mapper.add_scan(s)
    early = np.isfinite(mapper.map().occupancy).sum() * 1.0
    for s in scans[40:]:
        mapper.add_scan(s)
    late = np.isfinite(mapper.map().occupancy).sum() * 1.0
    assert late > early > 0


def test_finish_without_scans_is_an_input_error():
    with pytest.raises(InputError, match="no laser scans"):
        Mapper(CFG, name="empty").finish()


def test_no_scan_after_finish():
    scans = _scans()
    mapper = Mapper(CFG)
    for s in scans[:30]:
        mapper.add_scan(s)
    mapper.finish()
    with pytest.raises(RuntimeError):
        mapper.add_scan(scans[30])


def test_going_on_from_the_back_ends_solutions_is_counted_and_deterministic():
    # thresholds below every correction: the filter goes on from each new solution that scores higher
    cfg = CFG.updated({"backend": {"reanchor_xy": 1e-6, "reanchor_theta": 1e-6, "reanchor_evidence": 1.0}})
    runs = []
    for _ in range(2):
        mapper = Mapper(cfg)
        live = np.array([mapper.add_scan(s) for s in _scans(cfg)])
        runs.append((mapper.finish(), live))
    (a, live_a), (b, live_b) = runs
    assert a.report["backend"]["reanchors"] > 0
    np.testing.assert_array_equal(a.trajectory.poses, b.trajectory.poses)
    np.testing.assert_array_equal(live_a, live_b)
    np.testing.assert_array_equal(np.nan_to_num(a.map.occupancy, nan=-1), np.nan_to_num(b.map.occupancy, nan=-1))
    # the live pose stays with the trajectory through each re-anchoring
    d = relative(a.trajectory.poses, live_a)
    assert np.hypot(d[:, 0], d[:, 1]).max() < 0.5
