"""
What the recorder records and where: its options, the lanes (robots), the topics, bag names.

No rclpy. A `LaneSpec` per robot namespace (its plan, model-parameters and stamp topics, the
patterns of its relative topics, its per_run directory) becomes a `Lane` of `recorder.Recorder`
(the run it follows, its run file, its pre-roll); a `Topic` is a recorded topic with its roles
in the lanes, its latched copy and its loss counts.
"""
import os
import tempfile
from dataclasses import dataclass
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
    """The recorder's parameters the core uses (see ros/recorder_config.py)."""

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


@dataclass(eq=False)
class Lane:
    """
    One robot (namespace) at run time: its topics, the run followed, (per_run) its run file.

    per_run: also its own pre-roll (files per namespace); continuous: the session file holds
    every lane's topics and the pre-roll keeps only its stamp topic's messages (to count a
    late run's). label: '' with one unnamed lane (the log lines as for one robot), else 'NS: '.
    """

    namespace: str
    plan_topic: str
    rate_topic: str
    stamp_topic: str
    patterns: tuple
    out_dir: Path
    label: str
    splitter: RunSplitter
    pre_roll: PreRoll         # written items (topic, log_time, publish_time, data, seq)
    run: object = None        # the open `runs.Run`
    span: object = None       # the `cdr.PlanSpan` of the open run
    run_lost: int = 0         # samples of the open run found lost so far (holes, DDS)
    run_skipped: int = 0      # ... found skipped by the stream after a stall
    rate_hz: float = None     # rate_hz of the latest model parameters
    file: object = None       # per_run: the open run file (_File)

    def start_run(self, run, span):
        """Follow a new run (a `runs.Run` of the plan span, a `cdr.PlanSpan`)."""
        self.run, self.span, self.run_lost, self.run_skipped = run, span, 0, 0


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
    lanes: tuple = ()         # per_run: the lanes whose run files hold it
    source: object = None     # what the node takes its messages from (opaque here)
    latest: tuple = None      # (data, log_time, publish_time) of a latched topic
    last_seq: int = None      # publication sequence number of the last message taken
    publishers: int = 0       # matched publishers when the last batch was taken
    lost: int = 0             # messages never taken: gaps in the publication sequence numbers
    rmw_lost: int = 0         # messages rmw reported lost (message-lost events)

    def __post_init__(self):
        # More than a write per message:
        self.special = self.transient_local or self.plan is not None or self.rate is not None
