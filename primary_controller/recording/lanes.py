# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
What the recorder records and where: its options, the lanes (robots), the topics, bag names.

No rclpy. A `LaneSpec` per robot namespace (its plan, model-parameters and stamp topics, the
patterns of its relative topics, its per_run directory) becomes a `Lane` of `recorder.Recorder`
(the runs it follows, `LaneRun`, with their run files; the runs queued, `QueuedRun`; its
pre-roll); a `Topic` is a recorded topic with its roles in the lanes, its latched copy and its
loss counts.
"""
import os
import tempfile
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from ..stamps import split_ns
from . import rosbag2
from .runs import PreRoll, RunSplitter


class OutputError(Exception):
    """The output directory or a bag file cannot be written."""


def prepare_output_dir(path):
    """Create the directory path if missing and check that a file can be made in it."""
    if path.exists() and not path.is_dir():
        raise OutputError(f'cannot use output_dir {str(path)!r}: not a directory')
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix='.probe-', dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise OutputError(f'cannot use output_dir {str(path)!r}: '
                          f'{err.strerror or err}') from None


def bag_name(prefix, stamp_ns):
    """Bag name from a UTC time, e.g. run_20261214T010203_123456789 (sorts by time)."""
    seconds, nanos = split_ns(int(stamp_ns))
    text = datetime.fromtimestamp(seconds, tz=timezone.utc).strftime('%Y%m%dT%H%M%S')
    return f'{prefix}_{text}_{nanos:09d}'


def flush_tick_s(max_unflushed_s):
    """Return the period (s) of the flush check: a fifth of the bound, within [5 ms, 50 ms]."""
    return max(0.005, min(0.05, max_unflushed_s / 5.0))


@dataclass(frozen=True)
class RecordingOptions:
    """The recorder's parameters the core uses (see control/recorder_config.py)."""

    output_dir: Path
    per_run: bool = True       # split per_run (else continuous)
    compression: str = 'zstd'
    chunk_size: int = rosbag2.DEFAULT_CHUNK_SIZE
    max_unflushed_s: float = 0.5
    run_tail_s: float = 0.5
    pre_roll_s: float = 0.5
    late_plan_s: float = 10.0
    queue_depth: int = 10000   # named in the loss lines; the stop counts up to it per topic
    multi: bool = False        # namespaces given: log lines and custom_data name the lane


@dataclass(frozen=True)
class LaneSpec:
    """One robot to record: namespace, plan, model-parameters and stamp topics, patterns."""

    namespace: str
    plan_topic: str
    rate_topic: str
    stamp_topic: str
    patterns: tuple = ()      # compiled regexes of its relative `topics` entries
    out_dir: Path = None      # where its per_run files go (None: output_dir)
    stop_topic: str = None    # the controller's ~/stops (None: plan_topic's sibling 'stops')

    def stops(self):
        """Return the stop topic: stop_topic, else the sibling 'stops' of plan_topic."""
        return self.stop_topic or self.plan_topic.rpartition('/')[0] + '/stops'


@dataclass(eq=False)
class Lane:
    """
    One robot (namespace) at run time: its topics, the runs followed and queued.

    runs: the `LaneRun`s open, oldest first (per_run: each with its file; runs of back-to-back
    motions overlap by the tail of one and the pre-roll of the next); queued: the `QueuedRun`s
    whose plans came before their pre-roll began, by t_start. pre_roll: the items received
    lately (per_run: every item of the lane; continuous: its stamp topic's), kept for the
    pre-roll of a run and for a plan delivered late. label: '' with one unnamed lane (the log
    lines as for one robot), else 'NS: '.
    """

    namespace: str
    plan_topic: str
    rate_topic: str
    stamp_topic: str
    patterns: tuple
    out_dir: Path
    label: str
    splitter: RunSplitter
    pre_roll: PreRoll         # items (topic, log_time, publish_time, data, seq)
    stop_topic: str = None    # ~/stops: a stop closes its run at rest, drops withdrawn ones
    rate_hz: float = None     # rate_hz of the latest model parameters
    withdrawn: set = field(default_factory=set)   # t_start of the plans a stop withdrew
    runs: list = field(default_factory=list)      # open `LaneRun`s, oldest first
    queued: list = field(default_factory=list)    # `QueuedRun`s, by t_start

    def known_runs(self):
        """Return the runs open and queued (objects with a span)."""
        return self.runs + self.queued


@dataclass(eq=False)
class LaneRun:
    """A run being followed: its `runs.Run`, plan span, per_run file (_File), losses so far."""

    lane: Lane
    run: object
    span: object
    file: object = None       # per_run: its run file; continuous: None (the session file)
    lost: int = 0             # samples found lost so far (holes, DDS)
    skipped: int = 0          # ... found skipped by the stream after a stall


@dataclass(eq=False)
class QueuedRun:
    """
    A run whose plan came while others were open or queued and before its pre-roll began.

    It opens at open_ns (t_start - pre_roll_s); its file then starts with latched: the latched
    topics' latest messages when its plan came ({Topic: (data, log_time, publish_time)}, its
    plan included), logged at log_time (the plan's).
    """

    run: object
    span: object
    log_time: int
    latched: dict
    open_ns: int


@dataclass(eq=False)
class Topic:
    """A recorded topic: type, offered QoS (rosbag2 dicts), roles, latched copy, losses."""

    name: str
    type_name: str
    profiles: list
    type_hash: str
    transient_local: bool
    plan: Lane = None         # the lane whose plan topic it is: its new messages start runs
    rate: Lane = None         # ... model parameters topic: rate_hz, the samples' period
    stamped: Lane = None      # ... stamp topic: its header stamps tell when a run may close
    stop: Lane = None         # ... stop topic: a stop ends its run at rest (`runs.Run.stop`)
    lanes: tuple = ()         # per_run: the lanes whose run files hold it
    source: object = None     # what the node takes its messages from (opaque here)
    latest: tuple = None      # (data, log_time, publish_time) of a latched topic
    last_seq: int = None      # publication sequence number of the last message taken
    publishers: int = 0       # matched publishers when the last batch was taken
    lost: int = 0             # messages never taken: gaps in the publication sequence numbers
    rmw_lost: int = 0         # messages rmw reported lost (message-lost events)

    def __post_init__(self):
        # More than a write per message:
        self.special = (self.transient_local or self.plan is not None or self.rate is not None
                        or self.stop is not None)
