# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
r"""
The rosbag2 layer of a bag with MCAP storage: schemas, QoS, BagMetadata, the bag directory.

No rclpy in here: the recorder feeds serialized CDR bytes. What rosbag2 (Jazzy) writes and is
mirrored here, with the reference each piece follows:

* ``rosbag2_storage_mcap/src/mcap_storage.cpp`` (ros2/rosbag2): profile ``ros2``; one schema per
  type (``ros2msg``, name ``pkg/msg/Type``), one channel per topic with message encoding ``cdr``
  and channel metadata ``offered_qos_profiles`` (``serialize_rclcpp_qos_vector``) and
  ``topic_type_hash``; message log time = receive time, publish time = send (source) time;
  at close ``update_metadata`` writes a Metadata record named ``rosbag2`` whose
  ``serialized_metadata`` is the YAML of ``BagMetadata``.
* ``rosbag2_cpp/src/rosbag2_cpp/message_definitions/local_message_definition_source.cpp``: the
  schema text is the root ``.msg`` file, then every dependency once, depth-first, in sorted order,
  each as ``"\n" + "=" * 80 + "\nMSG: pkg/Type\n" + text`` (dependency names as written in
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

The MCAP file is written by `writer.BoundedMcapWriter` (`mcap.writer.Writer` with a bound on
the age of data not on disk); YAML by PyYAML in yaml-cpp's block style.
"""
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

import yaml

from ..stamps import join_ns, split_ns
from .writer import BoundedMcapWriter, COMPRESSIONS, DEFAULT_CHUNK_SIZE  # noqa: F401

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
LIBRARY = 'primary_controller 0.1.0 (mcap-python writer)'
METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
STORAGE_IDENTIFIER = 'mcap'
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
    sec, nanosec = split_ns(ns)
    return {'sec': sec, 'nsec': nanosec}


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


class _Rosbag2Dumper(yaml.SafeDumper):
    """
    PyYAML in yaml-cpp's block style (rosbag2 writes metadata with yaml-cpp).

    Sequences indented inside mappings, null as ~.
    """

    def increase_indent(self, flow=False, indentless=False):
        return super().increase_indent(flow, False)


_Rosbag2Dumper.add_representer(
    type(None), lambda dumper, _: dumper.represent_scalar('tag:yaml.org,2002:null', '~'))


def dump_yaml(node):
    """Return block-style YAML of node, as yaml-cpp's YAML::Dump writes it (no final newline)."""
    return yaml.dump(node, Dumper=_Rosbag2Dumper, default_flow_style=False, sort_keys=False,
                     allow_unicode=True, width=1 << 20).rstrip('\n').removesuffix('\n...')


def offered_qos_profiles_yaml(profiles):
    """Channel metadata value `offered_qos_profiles` (serialize_rclcpp_qos_vector, version 9)."""
    return dump_yaml(list(profiles))


def parse_offered_qos_profiles(text):
    """Profiles (version-9 dicts) back from an `offered_qos_profiles` string; [] if unreadable."""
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
    return join_ns(int(duration.get('sec', 0)), int(duration.get('nsec', 0)))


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
    """Return the BagMetadata (version 9) of a one-file MCAP bag, a dict in rosbag2's order."""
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
            self.mcap = BoundedMcapWriter(self.path, compression, chunk_size, max_unflushed_s,
                                          PROFILE, LIBRARY, fsync=fsync)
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

    def write(self, topic, log_time, publish_time, data):
        """Write one serialized message of a registered topic."""
        self.mcap.add_message(self._topics[topic].channel_id, log_time, publish_time, data)

    def write_batch(self, messages):
        """Write [(channel_id, log_time, publish_time, data)] (ids from add_topic), in order."""
        self.mcap.add_messages(messages)

    @property
    def message_count(self):
        """Messages written so far."""
        return self.mcap.message_count

    def metadata(self, custom_data=None):
        """Return the BagMetadata of what was written so far (custom_data: str -> str or None)."""
        counts = self.mcap.channel_message_counts
        for entry in self._topics.values():
            entry.summary.message_count = counts.get(entry.channel_id, 0)
        return bag_metadata(self.path.name, [t.summary for t in self._topics.values()],
                            self.mcap.message_count, self.mcap.message_start_time,
                            self.mcap.message_end_time, custom_data)

    def close(self, custom_data=None):
        """
        Finish the MCAP (rosbag2 metadata record, summary, footer), then metadata.yaml.

        custom_data goes into BagMetadata's custom_data (str -> str).
        """
        metadata = self.metadata(custom_data)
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
