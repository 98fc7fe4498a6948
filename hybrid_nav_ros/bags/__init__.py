"""Bags: read-only reading, writing and describing rosbag2 bags; no rclpy here.

The recorder and player nodes, ``hybrid-nav bag-info`` and ``hybrid-nav evaluate`` are the
users. See :mod:`.reader`, :mod:`.writer`, :mod:`.qos` and :mod:`.errors`.
"""

from .errors import (BagEmptyError, BagError, BagReadError, BagTopicError, BagTypeError,
                     BagVersionError, BagWriteError)
from .reader import BagInfo, BagMessage, BagReader, TopicSummary, header_stamp_ns
from .writer import BagWriter, timestamped_bag_path

__all__ = [
    'BagEmptyError', 'BagError', 'BagInfo', 'BagMessage', 'BagReadError', 'BagReader',
    'BagTopicError', 'BagTypeError', 'BagVersionError', 'BagWriteError', 'BagWriter',
    'TopicSummary', 'header_stamp_ns', 'timestamped_bag_path',
]
