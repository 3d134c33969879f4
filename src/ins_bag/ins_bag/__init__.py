"""rosbag2-compatible MCAP recording, playback, inspection and recovery for the INS graph.

Files are MCAP with the ``ros2`` profile (``cdr`` messages, ``ros2msg`` schemas) plus a rosbag2
``metadata.yaml``, readable by rosbags, the mcap tools and ``ros2 bag``. The writer is our own
MCAP record layer (:mod:`.mcap_records`, :mod:`.mcap_writer`; chunks, indexes, summary, CRCs);
the reader gives messages in log-time order through the index with bounded memory, also from
other writers' files (unchunked, unindexed, grouped by topic); ROS 1 bags are named, not
relabelled.

Vocabulary: ``log_time_ns`` (when the recorder received a message) and ``publish_time_ns`` (its
header stamp where it has one), integer ns; ``topic`` fully qualified (``/robot1/imu/data_raw``);
``data`` the CDR bytes. Only :mod:`.recorder`, :mod:`.player` and :mod:`.rosmsg` import rclpy.

Public surface: :class:`BagReader` / :class:`BagMessage`, :class:`BagWriter`, :func:`bag_info`,
:func:`recover`, and the errors :class:`BagError`, :class:`BagFormatError`,
:class:`BagWriteError`.
"""

from __future__ import annotations

from ins_common.lazy import lazy_exports

_EXPORTS = {
    "BagReader": "ins_bag.reader", "BagMessage": "ins_bag.reader",
    "BagWriter": "ins_bag.writer", "bag_info": "ins_bag.info", "recover": "ins_bag.recover",
    "BagError": "ins_bag.errors", "BagFormatError": "ins_bag.errors",
    "BagWriteError": "ins_bag.errors",
}
__all__, __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
