"""Bag I/O, split by what it does (in the manner of rosbags' rosbag2 package).

``writer`` (incremental rosbag2/MCAP writing), ``metadata`` (metadata.yaml, the stored run
configuration), ``mcap_scan`` (the raw record stream, damage-tolerant), ``reader``
(deserialized reading, recovery of damaged bags), ``types`` (the type store), ``errors``.
Bags are rosbag2 directories (metadata.yaml + .mcap) with ``ros2msg`` schemas and ``cdr``
messages, so rosbags and a real ``ros2 bag`` read them. No rclpy.
"""

from analyzer_node.bag.errors import BagError
from analyzer_node.bag.mcap_scan import RawScan, Record, mcap_files, scan_raw
from analyzer_node.bag.metadata import CONFIG_KEY, read_config, read_metadata
from analyzer_node.bag.reader import read_messages, recover_bag
from analyzer_node.bag.types import BASE_STORE, load_msgdefs, make_typestore
from analyzer_node.bag.writer import BagWriter

__all__ = [
    "BASE_STORE",
    "CONFIG_KEY",
    "BagError",
    "BagWriter",
    "RawScan",
    "Record",
    "load_msgdefs",
    "make_typestore",
    "mcap_files",
    "read_config",
    "read_messages",
    "read_metadata",
    "recover_bag",
    "scan_raw",
]
