"""Opening ROS bags and reading their raw messages: ROS 1 ``.bag`` and ROS 2 bags (a bag folder, or a
single ``.db3`` / ``.mcap`` file), all through ``rosbags.highlevel.AnyReader`` with the Livox message
types registered. Every failure of rosbags becomes an :class:`~coopslam.errors.InputError` naming the bag.

**Bags that rosbags cannot open.** rosbags' ROS 1 reader requires every index-data record's stored size
to equal 12 bytes per entry. Bags written by ROS C Turtle (rosbag before 1.1.15, 2010) stored a wrong
size there; ROS's own ``rosbag`` ignores the size, rosbags rejects the bag (an ``AssertionError`` inside
``rosbags.rosbag1.Reader.open``). ``../shared/data/rosbag/laser_scan_matcher_demo.bag`` is such a bag:
its first index-data record says 5,560 bytes for 278 entries (3,336 bytes). rosbags has no unindexed
mode, no reindexing and no tolerant option, and ``rosbags-convert`` uses the same reader, so there is no
rosbags fallback: such a bag raises :class:`~coopslam.errors.InputError` explaining this. The remedy is to
rewrite the bag with ROS 1's ``rosbag`` (e.g. ``rosbag filter old.bag new.bag "True"`` in a ROS Noetic
environment), which writes fresh index records. ``rosbag reindex`` rebuilds only the index section at the
end of the file and leaves the per-chunk records in place, so it is not expected to help.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ...errors import InputError
from ..cloud import LIVOX_MSGTYPES, register_livox_types, ros2_typestore

__all__ = ["open_reader", "messages", "deserialize", "header_stamp"]


def _cannot_open(path: Path, err: BaseException) -> InputError:
    if isinstance(err, AssertionError):
        return InputError(
            str(path),
            "rosbags cannot read this bag: its ROS 1 reader rejected the bag's index records (a consistency "
            "check failed; ROS C Turtle's rosbag, before 1.1.15, wrote index-data records with a wrong size, "
            "which ROS's own rosbag tolerates and rosbags does not). rosbags has no unindexed or reindexing "
            "mode to fall back on. Rewrite the bag with ROS 1's rosbag, which writes fresh index records "
            '(e.g. `rosbag filter in.bag out.bag "True"`), and read the new file.',
        )
    text = " ".join(str(a) for a in err.args) or type(err).__name__
    return InputError(str(path), f"rosbags cannot read this bag: {text}")


@contextmanager
def open_reader(path: Path):
    """An open ``AnyReader`` on ``path`` with the Livox types registered; errors become InputError."""
    from rosbags.highlevel import AnyReader

    try:
        reader = AnyReader([path], default_typestore=ros2_typestore())
        reader.open()
    except FileNotFoundError as err:
        if path.is_dir():
            raise InputError(str(path), "not a ROS 2 bag folder (no metadata.yaml)") from err
        raise InputError(str(path), f"not a bag: {err}") from err
    except Exception as err:  # rosbags raises AnyReaderError, ReaderError, AssertionError, ...
        raise _cannot_open(path, err) from err
    try:
        if any(c.msgtype in LIVOX_MSGTYPES for c in reader.connections):
            try:
                register_livox_types(reader.typestore)
            except Exception as err:
                raise InputError(str(path), f"cannot register the Livox message types: {err}") from err
        yield reader
    finally:
        try:
            reader.close()
        except Exception:  # closing after a failure must not hide it
            pass


def messages(path: Path, reader, connections) -> Iterator[tuple[object, int, bytes]]:
    """``reader.messages(connections)`` with rosbags' errors turned into InputError."""
    if not connections:
        return
    it = reader.messages(connections=connections)
    while True:
        try:
            item = next(it)
        except StopIteration:
            return
        except Exception as err:
            raise InputError(str(path), f"cannot read messages: {err}") from err
        yield item


def deserialize(path: Path, reader, raw, conn, where: str):
    """One message decoded; ``where`` names it in the InputError when it cannot be."""
    try:
        return reader.deserialize(raw, conn.msgtype)
    except Exception as err:
        raise InputError(str(path), f"{where}: cannot decode {conn.msgtype}: {err}") from err


def header_stamp(header, bag_ns: int) -> float:
    """Seconds of a message's header stamp, or of the bag's receive time when the header stamp is 0."""
    s = header.stamp
    if s.sec == 0 and s.nanosec == 0:
        return bag_ns * 1e-9
    return s.sec + 1e-9 * s.nanosec
