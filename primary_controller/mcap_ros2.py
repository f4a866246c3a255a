"""rosbag2-compatible MCAP: schemas from .msg files, QoS YAML, time-bounded chunk writer, recovery.

No rclpy in here: the recorder node feeds it serialized CDR bytes, the `recover` CLI calls
:func:`recover`. What rosbag2 (Jazzy) writes and what is mirrored here, with the reference each
piece follows:

* ``rosbag2_storage_mcap/src/mcap_storage.cpp`` (ros2/rosbag2): profile ``ros2``; one schema per
  type (``ros2msg``, name ``pkg/msg/Type``), one channel per topic with message encoding ``cdr``
  and channel metadata ``offered_qos_profiles`` (``serialize_rclcpp_qos_vector``) and
  ``topic_type_hash``; message log time = receive time, publish time = send (source) time;
  at close ``update_metadata`` writes a Metadata record named ``rosbag2`` whose
  ``serialized_metadata`` is the YAML of ``BagMetadata``.
* ``rosbag2_cpp/src/rosbag2_cpp/message_definitions/local_message_definition_source.cpp``: the
  schema text is the root ``.msg`` file, then every dependency once, depth-first, in sorted order,
  each as ``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n" + text`` (dependency names as written in
  the field, unqualified ones prefixed with the package of the file that names them).
* ``rosbag2_storage/src/rosbag2_storage/qos.cpp`` and ``include/rosbag2_storage/yaml.hpp``
  (metadata version 9, Jazzy): QoS as a YAML sequence of maps with keys history, depth,
  reliability, durability, deadline, lifespan, liveliness, liveliness_lease_duration,
  avoid_ros_namespace_conventions; policies as ``rmw_qos_*_policy_to_str`` strings
  (``unknown`` for UNKNOWN), durations as ``{sec, nsec}``.  ``BagMetadata`` keys: version,
  storage_identifier, duration, starting_time, message_count, topics_with_message_count,
  compression_format, compression_mode, relative_file_paths, files, custom_data, ros_distro.
* Bag layout as ``ros2 bag record -s mcap -o NAME``: a directory ``NAME/`` holding
  ``NAME_0.mcap`` and ``metadata.yaml`` (``rosbag2_bagfile_information:`` + BagMetadata).

The MCAP records themselves follow the MCAP specification (mcap.dev/spec); record classes come
from the ``mcap`` package, the writer and the chunk policy are our own: a chunk is closed (written,
flushed and fsync'ed) when its oldest message is older than ``max_unflushed_s`` or when it holds
more than ``chunk_size`` bytes, so a SIGKILL or power loss loses at most that much data.
"""
import json
import os
import re
import struct
import time
import zlib
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment, AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Message,
    MessageIndex, Metadata, MetadataIndex, Schema, Statistics, SummaryOffset,
)
from mcap.stream_reader import breakup_chunk

MAGIC = b'\x89MCAP0\r\n'
PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
LIBRARY = 'primary_controller mcap_ros2 0.1.0'
METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
STORAGE_IDENTIFIER = 'mcap'
DEFAULT_CHUNK_SIZE = 768 * 1024  # mcap::DefaultChunkSize, the rosbag2 default
COMPRESSIONS = ('zstd', 'lz4', 'none')
DELIMITER = '=' * 80
DURATION_INFINITE_NS = 9223372036854775807  # RMW_DURATION_INFINITE {9223372036, 854775807}

# rosbag2 local_message_definition_source.cpp: field types ("foo_msgs/Bar" in "foo_msgs/Bar[] x")
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string'))
_ROS_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_NAME = re.compile(rf'^({_ROS_NAME})/(?:({_ROS_NAME})/)?({_ROS_NAME})$')


# ----------------------------------------------------------------------------------------------
# Message definitions (schema data)
# ----------------------------------------------------------------------------------------------

def _default_share_lookup(package):
    """Share directory of an installed package (ament index)."""
    from ament_index_python.packages import get_package_share_directory
    return get_package_share_directory(package)


def split_type_name(type_name):
    """('pkg', 'msg', 'Type') of 'pkg/msg/Type' or 'pkg/Type'; ValueError otherwise."""
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise ValueError(f'not a ROS type name: {type_name!r}')
    package, namespace, name = match.groups()
    return package, namespace or 'msg', name


def msg_dependencies(text, package):
    """Sorted non-primitive field types of a .msg text, qualified as rosbag2 does."""
    deps = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in _PRIMITIVES:
            continue
        deps.add(name if '/' in name else f'{package}/{name}')
    return sorted(deps)


def message_definition(type_name, share_lookup=_default_share_lookup):
    """Full ros2msg schema text of a type, from the installed share/<pkg>/msg/*.msg files."""
    seen = set()

    def load(name):
        package, namespace, short = split_type_name(name)
        path = Path(share_lookup(package)) / namespace / f'{short}.msg'
        return package, path.read_text(encoding='utf-8')

    def append(name, depth):
        if depth <= 0:
            raise RecursionError(f'message definition of {type_name} nests too deep')
        package, text = load(name)
        out = text
        for dep in msg_dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                out += f'\n{DELIMITER}\nMSG: {dep}\n' + append(dep, depth - 1)
        return out

    return append(type_name, 50)


def type_description_hash(type_name, share_lookup=_default_share_lookup):
    """RIHS01 hash of a type from its installed .json type description, '' if unavailable."""
    try:
        package, namespace, short = split_type_name(type_name)
        path = Path(share_lookup(package)) / namespace / f'{short}.json'
        data = json.loads(path.read_text(encoding='utf-8'))
    except (OSError, ValueError, LookupError):
        return ''
    full = f'{package}/{namespace}/{short}'
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == full:
            return entry.get('hash_string', '')
    return ''


# ----------------------------------------------------------------------------------------------
# QoS profiles and YAML in yaml-cpp's block style
# ----------------------------------------------------------------------------------------------

HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
               4: 'best_available'}
DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
              4: 'best_available'}
LIVELINESS = {0: 'system_default', 1: 'automatic', 2: 'manual_by_node', 3: 'manual_by_topic',
              4: 'unknown', 5: 'best_available'}


def _duration(ns):
    """rmw_time_t as rosbag2 writes it: {sec, nsec}."""
    ns = max(0, int(ns))
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def qos_profile(history='keep_last', depth=10, reliability='reliable', durability='volatile',
                deadline_ns=DURATION_INFINITE_NS, lifespan_ns=DURATION_INFINITE_NS,
                liveliness='automatic', liveliness_lease_duration_ns=DURATION_INFINITE_NS,
                avoid_ros_namespace_conventions=False):
    """One offered QoS profile in rosbag2's version-9 form (policies as strings or rmw enums)."""
    def policy(value, names):
        return names.get(value, 'unknown') if isinstance(value, int) else str(value)
    return {
        'history': policy(history, HISTORY),
        'depth': int(depth),
        'reliability': policy(reliability, RELIABILITY),
        'durability': policy(durability, DURABILITY),
        'deadline': _duration(deadline_ns),
        'lifespan': _duration(lifespan_ns),
        'liveliness': policy(liveliness, LIVELINESS),
        'liveliness_lease_duration': _duration(liveliness_lease_duration_ns),
        'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions),
    }


_PLAIN = re.compile(r'[A-Za-z_/.][A-Za-z0-9_./-]*')
_RESERVED = frozenset(('true', 'false', 'yes', 'no', 'on', 'off', 'null', 'y', 'n', '~'))


def _scalar(value):
    """A YAML scalar as yaml-cpp emits it."""
    if value is None:
        return '~'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (int, float)):
        return repr(value)
    text = str(value)
    if _PLAIN.fullmatch(text) and text.lower() not in _RESERVED:
        return text
    return json.dumps(text)


def _yaml_lines(node, indent):
    pad = ' ' * indent
    lines = []
    if isinstance(node, dict):
        for key, value in node.items():
            if isinstance(value, (dict, list)) and value:
                lines.append(f'{pad}{key}:')
                lines.extend(_yaml_lines(value, indent + 2))
            else:
                lines.append(f'{pad}{key}: {_inline(value)}')
    else:
        for item in node:
            if isinstance(item, (dict, list)) and item:
                sub = _yaml_lines(item, indent + 2)
                lines.append(f'{pad}- {sub[0].lstrip()}')
                lines.extend(sub[1:])
            else:
                lines.append(f'{pad}- {_inline(item)}')
    return lines


def _inline(value):
    if isinstance(value, dict):
        return '{}'
    if isinstance(value, list):
        return '[]'
    return _scalar(value)


def dump_yaml(node):
    """Block-style YAML as yaml-cpp's YAML::Dump writes it (sequences indented inside maps)."""
    if isinstance(node, (dict, list)) and node:
        return '\n'.join(_yaml_lines(node, 0))
    return _inline(node)


def offered_qos_profiles_yaml(profiles):
    """Channel metadata value `offered_qos_profiles` (serialize_rclcpp_qos_vector, version 9)."""
    return dump_yaml(list(profiles))


def parse_offered_qos_profiles(text):
    """Profiles (version-9 dicts) back from an `offered_qos_profiles` string; [] if unreadable."""
    import yaml
    try:
        data = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    if not isinstance(data, list):
        return []
    profiles = []
    for item in data:
        if not isinstance(item, dict):
            continue
        try:
            profiles.append(qos_profile(
                item.get('history', 'unknown'), item.get('depth', 0),
                item.get('reliability', 'unknown'), item.get('durability', 'unknown'),
                _ns(item.get('deadline')), _ns(item.get('lifespan')),
                item.get('liveliness', 'unknown'), _ns(item.get('liveliness_lease_duration')),
                item.get('avoid_ros_namespace_conventions', False)))
        except (TypeError, ValueError):
            continue
    return profiles


def _ns(duration):
    if not isinstance(duration, dict):
        return 0
    return int(duration.get('sec', 0)) * 1_000_000_000 + int(duration.get('nsec', 0))


# ----------------------------------------------------------------------------------------------
# rosbag2 BagMetadata (version 9)
# ----------------------------------------------------------------------------------------------

@dataclass
class TopicSummary:
    """What BagMetadata says about one topic."""

    name: str
    type: str
    offered_qos_profiles: list
    type_description_hash: str = ''
    message_count: int = 0


def bag_metadata(relative_file, topics, message_count, start_ns, end_ns, custom_data=None):
    """BagMetadata (version 9) of a one-file MCAP bag, as a dict in rosbag2's key order."""
    if message_count:
        starting, duration = int(start_ns), max(0, int(end_ns) - int(start_ns))
    else:
        starting, duration = DURATION_INFINITE_NS, 0  # SequentialWriter's initial time_point::max
    return {
        'version': METADATA_VERSION,
        'storage_identifier': STORAGE_IDENTIFIER,
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': starting},
        'message_count': int(message_count),
        'topics_with_message_count': [
            {'topic_metadata': {
                'name': t.name,
                'type': t.type,
                'serialization_format': MESSAGE_ENCODING,
                'offered_qos_profiles': list(t.offered_qos_profiles),
                'type_description_hash': t.type_description_hash,
            }, 'message_count': int(t.message_count)} for t in topics],
        'compression_format': '',  # chunk compression is a storage option, not rosbag2's
        'compression_mode': '',
        'relative_file_paths': [relative_file],
        'files': [{
            'path': relative_file,
            'starting_time': {'nanoseconds_since_epoch': starting},
            'duration': {'nanoseconds': duration},
            'message_count': int(message_count),
        }],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ROS_DISTRO,
    }


def metadata_yaml_text(metadata):
    """Text of a bag directory's metadata.yaml."""
    return dump_yaml({'rosbag2_bagfile_information': metadata}) + '\n'


def write_metadata_yaml(bag_dir, metadata):
    """Write <bag_dir>/metadata.yaml atomically (temporary file, fsync, rename)."""
    bag_dir = Path(bag_dir)
    tmp = bag_dir / '.metadata.yaml.tmp'
    with open(tmp, 'w', encoding='utf-8') as stream:
        stream.write(metadata_yaml_text(metadata))
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(tmp, bag_dir / 'metadata.yaml')
    _fsync_dir(bag_dir)


def _fsync_dir(path):
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


# ----------------------------------------------------------------------------------------------
# MCAP writer with time-bounded chunks
# ----------------------------------------------------------------------------------------------

def _compressor(compression):
    if compression == 'zstd':
        import zstandard
        zstd = zstandard.ZstdCompressor(level=3)
        return 'zstd', zstd.compress
    if compression == 'lz4':
        import lz4.frame
        return 'lz4', lz4.frame.compress
    if compression in ('none', ''):
        return '', bytes
    raise ValueError(f'unknown compression {compression!r} (expected one of {COMPRESSIONS})')


def _record(record):
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


_MESSAGE_HEADER = struct.Struct('<BQHIQQ')


class McapWriter:
    """Chunked, compressed, indexed MCAP writer whose open chunk never gets older than a bound.

    Schema and channel records are written into the chunk just before the first message of the
    channel (as libmcap does), so every chunk that reached the disk is readable on its own.
    """

    def __init__(self, path, compression='zstd', chunk_size=DEFAULT_CHUNK_SIZE,
                 max_unflushed_s=0.5, profile=PROFILE, library=LIBRARY, fsync=True,
                 clock=time.monotonic):
        self.path = Path(path)
        self._compression, self._compress = _compressor(compression)
        self.chunk_size = int(chunk_size)
        self.max_unflushed_s = float(max_unflushed_s)
        self._fsync = fsync
        self._clock = clock
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o644)
        self._file = os.fdopen(fd, 'wb')
        self._pos = 0
        self._data_crc = 0
        self._schemas = {}
        self._channels = {}
        self._written_schemas = set()
        self._written_channels = set()
        self._sequences = {}
        self._chunk_indexes = []
        self._metadata_indexes = []
        self._attachment_indexes = []
        self.channel_message_counts = {}
        self.message_count = 0
        self.message_start_time = 0
        self.message_end_time = 0
        self._metadata_count = 0
        self._new_chunk()
        self._closed = False
        self._out(MAGIC + _record(Header(profile=profile, library=library)))
        self._sync()

    # -- building ------------------------------------------------------------------------------
    def add_schema(self, name, encoding, data):
        """Register a schema; returns its id (written lazily with its first channel)."""
        schema_id = len(self._schemas) + 1
        self._schemas[schema_id] = Schema(id=schema_id, name=name, encoding=encoding,
                                          data=bytes(data))
        return schema_id

    def add_channel(self, topic, message_encoding, schema_id, metadata):
        """Register a channel; returns its id (written lazily before its first message)."""
        if schema_id and schema_id not in self._schemas:
            raise ValueError(f'unknown schema id {schema_id}')
        channel_id = len(self._channels) + 1
        self._channels[channel_id] = Channel(id=channel_id, topic=topic,
                                             message_encoding=message_encoding,
                                             schema_id=schema_id, metadata=dict(metadata))
        self._sequences[channel_id] = 0
        return channel_id

    def add_message(self, channel_id, log_time, publish_time, data, sequence=None):
        """Append one message to the open chunk; closes the chunk when it is full or old."""
        if channel_id not in self._written_channels:
            self._write_channel_records(channel_id)
        if sequence is None:
            sequence = self._sequences[channel_id] = self._sequences[channel_id] + 1
        chunk = self._chunk
        offset = len(chunk)
        chunk += _MESSAGE_HEADER.pack(Opcode.MESSAGE, 22 + len(data), channel_id,
                                      sequence & 0xFFFFFFFF, log_time, publish_time)
        chunk += data
        index = self._chunk_message_index.get(channel_id)
        if index is None:
            index = self._chunk_message_index[channel_id] = []
        index.append((log_time, offset))
        if self._chunk_messages == 0:
            self._chunk_oldest = self._clock()
            self._chunk_start = self._chunk_end = log_time
        else:
            self._chunk_start = min(self._chunk_start, log_time)
            self._chunk_end = max(self._chunk_end, log_time)
        self._chunk_messages += 1
        if self.message_count == 0:
            self.message_start_time = self.message_end_time = log_time
        else:
            self.message_start_time = min(self.message_start_time, log_time)
            self.message_end_time = max(self.message_end_time, log_time)
        self.message_count += 1
        self.channel_message_counts[channel_id] = self.channel_message_counts.get(
            channel_id, 0) + 1
        if len(chunk) >= self.chunk_size:
            self.flush()
        else:
            self.flush_if_due()

    def add_metadata(self, name, metadata):
        """Write a Metadata record (outside chunks, after the data written so far)."""
        self._finish_chunk()
        record = _record(Metadata(name=name, metadata=dict(metadata)))
        self._metadata_indexes.append(MetadataIndex(offset=self._pos, length=len(record),
                                                    name=name))
        self._metadata_count += 1
        self._out(record)

    def add_attachment(self, log_time, create_time, name, media_type, data):
        """Write an Attachment record (outside chunks)."""
        self._finish_chunk()
        record = _record(Attachment(create_time=create_time, log_time=log_time, name=name,
                                    media_type=media_type, data=bytes(data)))
        self._attachment_indexes.append(AttachmentIndex(
            offset=self._pos, length=len(record), log_time=log_time, create_time=create_time,
            data_size=len(data), name=name, media_type=media_type))
        self._out(record)

    # -- flushing ------------------------------------------------------------------------------
    @property
    def unflushed_age(self):
        """Seconds since the oldest message of the open chunk was added (0 if none)."""
        return self._clock() - self._chunk_oldest if self._chunk_messages else 0.0

    def flush_if_due(self, lead_s=0.0):
        """Close the chunk if its oldest message would exceed the bound within lead_s."""
        if self._chunk_messages and self.unflushed_age + lead_s >= self.max_unflushed_s:
            self.flush()
            return True
        return False

    def flush(self):
        """Write the open chunk and its message indexes, flush and fsync the file."""
        self._finish_chunk()
        self._sync()

    def finish(self):
        """Write the last chunk, DataEnd, the summary section, the footer; close the file."""
        if self._closed:
            return
        self._finish_chunk()
        self._out(_record(DataEnd(data_section_crc=self._data_crc)))
        summary_start = self._pos
        builder = RecordBuilder()
        offsets = []

        def group(opcode, records):
            start = builder.count
            for record in records:
                record.write(builder)
            if builder.count > start:
                offsets.append(SummaryOffset(group_opcode=opcode,
                                             group_start=summary_start + start,
                                             group_length=builder.count - start))

        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [self.statistics()])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        summary = builder.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 20, summary_start,
                                     summary_offset_start), crc)
        footer = _record(Footer(summary_start=summary_start,
                                summary_offset_start=summary_offset_start, summary_crc=crc))
        self._out(summary + footer + MAGIC)
        self._sync()
        self._file.close()
        self._closed = True

    def abort(self):
        """Close the file descriptor without a summary (the file stays recoverable)."""
        if not self._closed:
            self._closed = True
            try:
                self._file.close()
            except OSError:
                pass

    @property
    def closed(self):
        """True once finish() or abort() ran."""
        return self._closed

    def statistics(self):
        """The Statistics record of what was written so far."""
        return Statistics(
            message_count=self.message_count, schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=len(self._attachment_indexes),
            metadata_count=self._metadata_count, chunk_count=len(self._chunk_indexes),
            message_start_time=self.message_start_time, message_end_time=self.message_end_time,
            channel_message_counts=dict(sorted(self.channel_message_counts.items())))

    # -- internals -----------------------------------------------------------------------------
    def _new_chunk(self):
        self._chunk = bytearray()
        self._chunk_message_index = {}
        self._chunk_messages = 0
        self._chunk_oldest = 0.0
        self._chunk_start = self._chunk_end = 0

    def _write_channel_records(self, channel_id):
        channel = self._channels[channel_id]
        if channel.schema_id and channel.schema_id not in self._written_schemas:
            self._chunk += _record(self._schemas[channel.schema_id])
            self._written_schemas.add(channel.schema_id)
        self._chunk += _record(channel)
        self._written_channels.add(channel_id)

    def _finish_chunk(self):
        if not self._chunk_messages:
            return
        raw = bytes(self._chunk)
        data = self._compress(raw)
        chunk = _record(Chunk(compression=self._compression, data=data,
                              message_start_time=self._chunk_start,
                              message_end_time=self._chunk_end,
                              uncompressed_crc=zlib.crc32(raw), uncompressed_size=len(raw)))
        chunk_offset = self._pos
        builder = RecordBuilder()
        index_offsets = {}
        for channel_id, records in self._chunk_message_index.items():
            index_offsets[channel_id] = chunk_offset + len(chunk) + builder.count
            records.sort(key=lambda entry: entry[0])   # by log time (stable: file order on ties)
            MessageIndex(channel_id=channel_id, records=records).write(builder)
        indexes = builder.end()
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end,
            chunk_start_offset=chunk_offset, chunk_length=len(chunk),
            message_index_offsets=index_offsets, message_index_length=len(indexes),
            compression=self._compression, compressed_size=len(data),
            uncompressed_size=len(raw)))
        self._new_chunk()
        self._out(chunk + indexes)

    def _out(self, data):
        self._file.write(data)
        self._pos += len(data)
        self._data_crc = zlib.crc32(data, self._data_crc)

    def _sync(self):
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())


# ----------------------------------------------------------------------------------------------
# A rosbag2 bag directory holding one MCAP file
# ----------------------------------------------------------------------------------------------

def create_bag_dir(output_dir, name):
    """Create output_dir/name (or name-1, name-2, ...: never an existing one); return the path."""
    output_dir = Path(output_dir)
    for k in range(10000):
        candidate = output_dir / (name if k == 0 else f'{name}-{k}')
        try:
            candidate.mkdir()
        except FileExistsError:
            continue
        return candidate
    raise FileExistsError(f'no free bag name for {output_dir / name}')


@dataclass
class _Topic:
    channel_id: int
    summary: TopicSummary


class Ros2BagWriter:
    """A bag as `ros2 bag record -s mcap -o NAME` leaves it: NAME/NAME_0.mcap + metadata.yaml."""

    def __init__(self, output_dir, name, compression='zstd', chunk_size=DEFAULT_CHUNK_SIZE,
                 max_unflushed_s=0.5, share_lookup=_default_share_lookup, fsync=True):
        self.bag_dir = create_bag_dir(output_dir, name)
        self.path = self.bag_dir / f'{self.bag_dir.name}_0.mcap'
        self._share_lookup = share_lookup
        try:
            self.mcap = McapWriter(self.path, compression, chunk_size, max_unflushed_s,
                                   fsync=fsync)
        except BaseException:
            _remove_empty_dir(self.bag_dir)
            raise
        self._schema_ids = {}
        self._topics = {}

    def add_topic(self, topic, type_name, offered_qos_profiles, type_hash='', definition=None):
        """Register a topic (schema once per type, one channel); returns the channel id."""
        if topic in self._topics:
            return self._topics[topic].channel_id
        schema_id = self._schema_ids.get(type_name)
        if schema_id is None:
            if definition is None:
                try:
                    definition = message_definition(type_name, self._share_lookup)
                except (OSError, LookupError, ValueError, RecursionError):
                    definition = ''   # no installed .msg: a channel without schema (id 0)
            schema_id = self.mcap.add_schema(type_name, SCHEMA_ENCODING,
                                             definition.encode('utf-8')) if definition else 0
            self._schema_ids[type_name] = schema_id
        if not type_hash:
            type_hash = type_description_hash(type_name, self._share_lookup)
        profiles = list(offered_qos_profiles)
        channel_id = self.mcap.add_channel(topic, MESSAGE_ENCODING, schema_id, {
            'offered_qos_profiles': offered_qos_profiles_yaml(profiles),
            'topic_type_hash': type_hash,
        })
        self._topics[topic] = _Topic(channel_id, TopicSummary(topic, type_name, profiles,
                                                              type_hash))
        return channel_id

    def has_topic(self, topic):
        """True if the topic has a channel in this bag."""
        return topic in self._topics

    def write(self, topic, log_time, publish_time, data):
        """Write one serialized message of a registered topic."""
        entry = self._topics[topic]
        self.mcap.add_message(entry.channel_id, log_time, publish_time, data)
        entry.summary.message_count += 1

    @property
    def message_count(self):
        """Messages written so far."""
        return self.mcap.message_count

    def metadata(self):
        """BagMetadata of what was written so far."""
        return bag_metadata(self.path.name, [t.summary for t in self._topics.values()],
                            self.mcap.message_count, self.mcap.message_start_time,
                            self.mcap.message_end_time)

    def close(self):
        """Finish the MCAP (rosbag2 metadata record, summary, footer), then metadata.yaml."""
        metadata = self.metadata()
        self.mcap.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(metadata)})
        self.mcap.finish()
        write_metadata_yaml(self.bag_dir, metadata)
        return self.path, self.mcap.message_count

    def abort(self):
        """Stop writing; the MCAP stays as far as it reached the disk (see recover())."""
        self.mcap.abort()


def _remove_empty_dir(path):
    try:
        path.rmdir()
    except OSError:
        pass


# ----------------------------------------------------------------------------------------------
# Recovery of a truncated file
# ----------------------------------------------------------------------------------------------

class RecoveryError(Exception):
    """The input cannot be recovered at all (not an MCAP file, nothing readable)."""


@dataclass
class RecoveryReport:
    """What recover() found and wrote."""

    input: Path
    output: Path
    messages: int = 0
    chunks: int = 0
    bad_chunks: int = 0
    bytes_used: int = 0
    bytes_total: int = 0
    complete: bool = False
    topics: dict = field(default_factory=dict)
    metadata_yaml: Path = None


def _iter_records(stream, report):
    """(opcode, body) of every complete record after the magic; stops at a cut or the footer."""
    head = stream.read(len(MAGIC))
    if head != MAGIC:
        raise RecoveryError(f'{report.input} is not an MCAP file (bad magic)')
    report.bytes_used = len(MAGIC)
    while True:
        prefix = stream.read(9)
        if len(prefix) < 9:
            return
        opcode, length = struct.unpack('<BQ', prefix)
        if length > report.bytes_total:
            return
        body = stream.read(length)
        if len(body) < length:
            return
        report.bytes_used += 9 + length
        yield opcode, body
        if opcode == Opcode.FOOTER:
            report.complete = True
            return


def _parse(opcode, body):
    stream = ReadDataStream(BytesIO(body))
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    reader = {
        Opcode.HEADER: Header, Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel,
        Opcode.CHUNK: Chunk, Opcode.METADATA: Metadata, Opcode.ATTACHMENT: Attachment,
    }.get(opcode)
    return reader.read(stream) if reader else None


def recover(in_path, out_path=None, compression='zstd', chunk_size=DEFAULT_CHUNK_SIZE,
            write_bag_metadata=True):
    """Rewrite the readable part of a (possibly truncated) MCAP file as a complete, indexed one.

    Reads the input as a stream and stops at the last complete record; chunks whose CRC or
    compression is broken are skipped. Never touches the input, never overwrites out_path.
    The output gets a fresh `rosbag2` metadata record; with write_bag_metadata, a
    metadata.yaml naming the output is also written next to it unless one exists there.
    """
    in_path = Path(in_path)
    out_path = Path(out_path) if out_path else in_path.with_name(
        in_path.name.removesuffix('.mcap') + '.recovered.mcap')
    if out_path.resolve() == in_path.resolve():
        raise RecoveryError('output must differ from input')
    if out_path.exists():
        raise FileExistsError(f'{out_path} exists; not overwriting it')
    report = RecoveryReport(input=in_path, output=out_path, bytes_total=in_path.stat().st_size)
    with open(in_path, 'rb') as stream:
        records = _iter_records(stream, report)
        first = next(records, None)
        if first is None or first[0] != Opcode.HEADER:
            raise RecoveryError(f'{in_path} has no complete MCAP header')
        header = _parse(*first)
        writer = McapWriter(out_path, compression, chunk_size, max_unflushed_s=3600.0,
                            profile=header.profile, library=header.library)
        try:
            _copy_records(records, writer, report)
            _finish_recovered(writer, report, write_bag_metadata)
        except BaseException:
            writer.abort()
            raise
    return report


def _copy_records(records, writer, report):
    schemas, channels = {}, {}   # old id -> new id
    schema_records, channel_records = {}, {}
    summaries = report.topics

    def on_schema(schema):
        if schema.id not in schemas:
            schema_records[schema.id] = schema
            schemas[schema.id] = writer.add_schema(schema.name, schema.encoding, schema.data)

    def on_channel(channel):
        if channel.id in channels or (channel.schema_id and channel.schema_id not in schemas):
            return
        channels[channel.id] = writer.add_channel(channel.topic, channel.message_encoding,
                                                  schemas.get(channel.schema_id, 0),
                                                  channel.metadata)
        channel_records[channel.id] = channel
        schema = schema_records.get(channel.schema_id)
        summaries.setdefault(channel.topic, TopicSummary(
            channel.topic, schema.name if schema else '',
            parse_offered_qos_profiles(channel.metadata.get('offered_qos_profiles', '')),
            channel.metadata.get('topic_type_hash', '')))

    def on_message(message):
        new_id = channels.get(message.channel_id)
        if new_id is None:
            return
        writer.add_message(new_id, message.log_time, message.publish_time, message.data,
                           sequence=message.sequence)
        summaries[channel_records[message.channel_id].topic].message_count += 1
        report.messages += 1

    handlers = {Schema: on_schema, Channel: on_channel, Message: on_message}
    for opcode, body in records:
        if opcode in (Opcode.DATA_END, Opcode.FOOTER):
            break
        try:
            record = _parse(opcode, body)
        except (McapError, ValueError, struct.error, UnicodeDecodeError):
            continue
        if isinstance(record, Chunk):
            try:
                inner = breakup_chunk(record, validate_crc=True)
            except Exception:  # any broken chunk (CRC, codec, framing) is skipped
                report.bad_chunks += 1
                continue
            report.chunks += 1
            for item in inner:
                handler = handlers.get(type(item))
                if handler:
                    handler(item)
        elif isinstance(record, Metadata):
            if record.name != 'rosbag2':   # regenerated below from what was recovered
                writer.add_metadata(record.name, record.metadata)
        elif isinstance(record, Attachment):
            writer.add_attachment(record.log_time, record.create_time, record.name,
                                  record.media_type, record.data)
        elif type(record) in handlers:
            handlers[type(record)](record)


def _finish_recovered(writer, report, write_bag_metadata):
    metadata = bag_metadata(report.output.name, list(report.topics.values()),
                            writer.message_count, writer.message_start_time,
                            writer.message_end_time)
    writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(metadata)})
    writer.finish()
    if write_bag_metadata and not (report.output.parent / 'metadata.yaml').exists():
        write_metadata_yaml(report.output.parent, metadata)
        report.metadata_yaml = report.output.parent / 'metadata.yaml'
