"""The truth file: written and read back unchanged, malformed files refused with the reason."""

from __future__ import annotations

import numpy as np
import pytest

from coopslam.errors import InputError
from coopslam.evaluation.truth import FORMAT, HenhouseTruth, TruthLine, TruthQuantity, read_truth, write_truth


def _truth() -> HenhouseTruth:
    lines = (
        TruthLine("aisle 1", (0.0, 0.5), (10.0, 0.5), (0.1, 0.5), (9.9, 0.5)),
        TruthLine("aisle 2", (0.0, 1.5), (10.0, 1.5)),
    )
    return HenhouseTruth(
        quantities=(TruthQuantity("house_length", 9.8, lines, unknown=0.0),
                    TruthQuantity("aisle_width", 0.82, lines[:1], unknown=1.0)),
        lengths={"house_length": 9.8, "aisle_width": 0.82},
        start_in_house=(1.0, 2.0, 0.5),
        outline_segments=np.array([[0.0, 0.0, 10.0, 0.0], [0.0, 2.0, 10.0, 2.0]]),
        outline_segment_kinds=("wall", "cage"),
        outline_circles=np.array([[5.0, 1.0, 0.1]]),
        outline_circle_kinds=("post",),
        files={"log": "henhouse.clf", "groundtruth": "groundtruth.tum"},
        seed=3,
        params={"layout": {"rows": 2}},
    )


def test_round_trip(tmp_path):
    path = write_truth(tmp_path / "truth.yaml", _truth())
    back = read_truth(path)
    assert back.quantity("house_length").lines == _truth().quantity("house_length").lines
    assert back.quantity("aisle_width").unknown == 1.0
    assert back.lengths == _truth().lengths and back.start_in_house == (1.0, 2.0, 0.5)
    np.testing.assert_array_equal(back.outline_segments, _truth().outline_segments)
    assert back.outline_segment_kinds == ("wall", "cage") and back.outline_circle_kinds == ("post",)
    assert back.seed == 3 and back.params == {"layout": {"rows": 2}}
    assert back.file("log", path) == tmp_path / "henhouse.clf"
    write_truth(tmp_path / "again.yaml", back)
    assert (tmp_path / "again.yaml").read_bytes() == path.read_bytes()


@pytest.mark.parametrize(
    "text,reason",
    [
        ("format: other\n", "not a coopslam-henhouse-truth file"),
        (f"format: {FORMAT}\nversion: 7\n", "version 7"),
        (f"format: {FORMAT}\nversion: 1\nquantities: []\n", "malformed truth file"),
        ("[unclosed\n", "not a truth file"),
    ],
)
def test_malformed_files_say_why(tmp_path, text, reason):
    path = tmp_path / "truth.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=reason):
        read_truth(path)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_truth(tmp_path / "none.yaml")
