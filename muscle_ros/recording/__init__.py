"""MCAP / rosbag2 recording (rosbag2 bag version 9 layout).  Pure Python: never imports rclpy at import time."""

from .cdr import fix_cdr, prepare_cdr, serialize_cdr
from .errors import BagFormatError, CdrError, RecordingError, RecordingInputError, SchemaError
from .node_record import GROUP_KIND, METADATA_NAME, GroupRecord, MetaKey, NodeRecord, read_node_record
from .qos import DEFAULT_QOS, QosProfile, dump_qos_yaml, parse_qos
from .reader import BagMessage, BagReader, TopicInfo
from .recover import RecoverSummary, recover
from .schema import definition_text, type_hash
from .writer import BagWriter, Compression, WriterStats

__all__ = [
    "BagWriter", "Compression", "WriterStats",
    "BagReader", "BagMessage", "TopicInfo",
    "recover", "RecoverSummary",
    "serialize_cdr", "fix_cdr", "prepare_cdr",
    "QosProfile", "DEFAULT_QOS", "dump_qos_yaml", "parse_qos",
    "definition_text", "type_hash",
    "METADATA_NAME", "GROUP_KIND", "MetaKey", "NodeRecord", "GroupRecord", "read_node_record",
    "RecordingError", "RecordingInputError", "SchemaError", "CdrError", "BagFormatError",
]
