# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder's core: every decision about what reaches the disk, without rclpy.

`Recorder` takes the messages of the recorded topics in batches, merges them by received time
and writes them with `rosbag2.Ros2BagWriter`: lanes (one per robot namespace), runs (a plan
message starts one: `runs.RunSplitter`, `runs.Run`), the pre-roll and late plans
(`runs.PreRoll`), opening and closing the files (per_run: one per run and lane; continuous: one
session file), the losses (`losses`: sequence gaps, holes in the stamp grid, rmw message-lost
counts, messages not written at a stop) and the custom_data and run reports of a closing file.
Injected, as `control.stream.StreamScheduler` takes its clock and publishers: the ROS clock (ns), a
logger (info, warning, error), the take from a topic's queue, the "file closed" callback and
one that brings the rmw message-lost counts up to date; so it runs without DDS in the tests
(test/test_recorder_core.py). One thread uses it: the node's take thread (then, once that one
ended, the main thread closes the files). See docs/recorder.md.
"""
import bisect
import operator
import time
from dataclasses import dataclass, field

from . import rosbag2
from .lanes import bag_name, flush_tick_s, Lane, LaneRun, Topic
from .losses import (CUSTOM_DATA_PREFIX, loss_custom_data, loss_summary, LossLog,
                     sequence_gaps)
from .recorder_runs import LaneRuns
from .runs import model_rate_hz, plan_period_ns, PreRoll, RunSplitter

DRAIN_TIMEOUT_S = 2.0
DRAIN_SETTLE_S = 0.05   # at a stop, queues still get this long for what DDS received before it
HORIZON_LAG_NS = 2_000_000   # a batch ends this long before its take: later arrivals wait a batch
TAKE_BATCH = 1000   # messages taken from one topic per batch (a backlog takes several)


@dataclass(eq=False)
class _File:
    """An open bag: its channels and the losses counted when each topic got its channel."""

    bag: object                 # rosbag2.Ros2BagWriter
    lane: Lane = None           # per_run: the lane whose run it holds; None: the session file
    run: LaneRun = None         # per_run: the run it holds
    channels: dict = field(default_factory=dict)       # Topic -> channel id
    lost_at_open: dict = field(default_factory=dict)   # Topic -> (lost, rmw_lost)


@dataclass
class Failure:
    """Why the recording stopped: the file or directory and the reason."""

    path: str
    reason: str


def _received(item):
    return item[0]


def _first_at(items, t_ns):
    """Return the index of the first item (topic, log_time, ...) logged at or after t_ns."""
    return bisect.bisect_left(items, t_ns, key=operator.itemgetter(1))


def _ignore(*_):
    pass


class Recorder(LaneRuns):
    """
    What reaches the disk, from batches of taken messages; see the module docstring.

    options: `RecordingOptions`; lanes: `LaneSpec`s (one per robot); shared_patterns: compiled
    regexes of the topics every lane's files hold. clock_ns() -> ROS time (ns); log: info(text),
    warning(text), error(text); take(topic, limit_ns, max_count) -> (items, publishers) takes up
    to max_count queued messages of a `Topic`, oldest first, the last one taken being the first
    received after limit_ns if any; items (received ns, topic, data, source ns, publication
    sequence number); publishers: matched publishers after the take; None if the topic can no
    longer be taken from. closed(path) is called when a file is complete;
    refresh_losses(topics) when a file opens or closes, to bring their rmw counts
    (`note_rmw_lost`) up to date; sim_time() ->
    True while the ROS clock is simulated (received times are then not log times); wall_ns,
    monotonic, sleep: the system clock (the received times' clock), the drain's clock and wait;
    open_bag(out_dir, name, compression, chunk_size, max_unflushed_s): a `rosbag2.Ros2BagWriter`.
    """

    def __init__(self, options, lanes, shared_patterns=(), *, clock_ns, log, take,
                 closed=None, refresh_losses=None, sim_time=None, wall_ns=time.time_ns,
                 monotonic=time.monotonic, sleep=time.sleep, take_batch=TAKE_BATCH,
                 open_bag=rosbag2.Ros2BagWriter):
        self.options = options
        self._per_run = options.per_run
        self._clock_ns, self._log, self._take_queue = clock_ns, log, take
        self._closed = closed or (lambda path: None)
        self._refresh_losses = refresh_losses or _ignore
        self._sim_time = sim_time or (lambda: False)
        self._wall_ns, self._monotonic, self._sleep = wall_ns, monotonic, sleep
        self._take_batch, self._open_bag = take_batch, open_bag
        self._log_loss = LossLog(log.error, monotonic)
        self.lanes = [self._lane(spec) for spec in lanes]
        self._shared_patterns = list(shared_patterns)
        self._run_topics = {t for lane in self.lanes
                            for t in (lane.plan_topic, lane.rate_topic, lane.stop_topic)}
        self._patterns = self._shared_patterns + [p for lane in self.lanes
                                                  for p in lane.patterns]
        self._flush_lead_s = flush_tick_s(options.max_unflushed_s) + HORIZON_LAG_NS / 1e9
        self.topics = []          # Topics taken from (adopted)
        self._carry = []          # taken items for the next batch (received after its limit)
        self._taken_to = 0        # the received time up to which the last batch took all
        self._session_file = None    # continuous: the one _File (per_run: each lane's file)
        self._session = dict.fromkeys(('runs', 'runs_incomplete', 'runs_failed', 'samples_lost',
                                       'samples_skipped'), 0)   # continuous
        self._receive_times = True   # the log times written are receive times (not sim time)
        self._said = set()        # warnings said once
        self._given_up = False    # a second signal: the stop drain ends at once
        self._aborted = False     # shut down: the stop drain ends at once
        self.drain_cut_short = None  # None, or the messages received before the stop not written
        self.failure = None
        self.closed_files = []
        if not self._per_run:
            self._open_file(None, bag_name('session', self._clock_ns()))

    def _lane(self, spec):
        opt = self.options
        return Lane(spec.namespace, spec.plan_topic, spec.rate_topic, spec.stamp_topic,
                    tuple(spec.patterns), spec.out_dir or opt.output_dir,
                    f'{spec.namespace}: ' if opt.multi else '', RunSplitter(opt.run_tail_s),
                    PreRoll(opt.pre_roll_s, opt.late_plan_s, operator.itemgetter(1)),
                    spec.stops())

    # -- topics (any thread: topic, wants; the take thread: adopt) -----------------------------
    def wants(self, name):
        """Return True if the topic is to be recorded."""
        return (self._per_run and name in self._run_topics
                or any(p.match(name) for p in self._patterns))

    def topic(self, name, type_name, profiles, type_hash, transient_local, source=None):
        """Return the `Topic` of a topic to record, with its roles in the lanes."""
        def lane_of(attr):
            return next((lane for lane in self.lanes if getattr(lane, attr) == name), None)
        owners = tuple(lane for lane in self.lanes
                       if name in (lane.plan_topic, lane.rate_topic, lane.stop_topic)
                       or any(p.match(name) for p in lane.patterns))
        return Topic(name, type_name, profiles, type_hash, transient_local,
                     plan=lane_of('plan_topic'), rate=lane_of('rate_topic'),
                     stamped=lane_of('stamp_topic'), stop=lane_of('stop_topic'),
                     lanes=owners or tuple(self.lanes), source=source)

    def adopt(self, topic):
        """Take from the topic from the next batch on; the open files that hold it get it."""
        self.topics.append(topic)
        for file in self._open_files(topic):
            self._add_channel(file, topic)

    def note_rmw_lost(self, topic, count):
        """Count messages of a topic that rmw reported lost (a message-lost event)."""
        topic.rmw_lost += count
        self._log_loss(('rmw', topic.name), f'rmw reports {count} messages of {topic.name} '
                       f'lost ({topic.rmw_lost} so far)')

    # -- batches -------------------------------------------------------------------------------
    def step(self):
        """Take a batch, write it, end the runs that are over, flush; True if more is queued."""
        batch, more = self._take(self._wall_ns() - HORIZON_LAG_NS)
        self.write(batch)
        self.housekeeping()
        return more

    def _take(self, limit):
        """
        Take queued messages received up to limit (ns); return (batch, more).

        batch: items sorted by received time. A topic stops at its first later message (kept
        for the next batch) or after take_batch messages; then the batch ends at that topic's
        last received time and more is True.
        """
        items, later = [], []
        now = self._wall_ns()
        for item in self._carry:   # received in the future: the system clock stepped back
            (items if item[0] <= limit or item[0] > now else later).append(item)
        held = {item[1] for item in later}   # these topics' next messages are later still
        end = limit
        for topic in self.topics:
            if topic in held:
                continue
            taken = self._take_queue(topic, limit, self._take_batch)
            if not taken or not taken[0]:
                continue
            queued, publishers = taken
            self._check_sequence(topic, [item[4] for item in queued], publishers)
            if queued[-1][0] > limit:
                later.append(queued.pop())
            elif len(queued) == self._take_batch:   # more may be queued: the batch ends here
                end = min(end, queued[-1][0])
            items += queued
        if end < limit:
            later += [item for item in items if item[0] > end]
            items = [item for item in items if item[0] <= end]
        items.sort(key=_received)
        self._carry = later
        self._taken_to = end
        return items, end < limit

    def _check_sequence(self, topic, sequence, publishers):
        """Count and log the messages a topic lost before they were taken (sequence gaps)."""
        gaps, first_gap = sequence_gaps(topic, sequence, publishers)
        if gaps:
            topic.lost += gaps
            self._log_loss(('sequence', topic.name),
                           f'lost {gaps} messages of {topic.name} before they were taken '
                           f'(publication sequence numbers {first_gap[0]}-{first_gap[1]}...; '
                           f'{topic.lost} so far; queue_depth {self.options.queue_depth})')

    def write(self, batch):
        """Write a batch sorted by received time: one writer call per run of plain messages."""
        if not batch or self.failure:
            return
        sim_time = self._sim_time()
        self._receive_times = not sim_time   # log times are receive times (stalls are seen)
        plain = []   # (topic, log_time, publish_time, data, sequence number)
        for received, topic, data, source_ns, sequence in batch:
            log_time = received
            if sim_time or not log_time:
                log_time = self._clock_ns()
            publish_time = source_ns or log_time
            if topic.special:
                self._write_plain(plain)
                plain = []
                self._record_special(topic, data, log_time, publish_time)
                if self.failure:
                    return
            else:
                plain.append((topic, log_time, publish_time, data, sequence))
        self._write_plain(plain)

    def _write_plain(self, items):
        """Write items (topic, log_time, publish_time, data, seq) into the files holding them."""
        if not items:
            return
        if not self._per_run:
            self._write_file(self._session_file, items)
        elif len(self.lanes) == 1:
            self._write_lane(self.lanes[0], items)
        else:
            for lane in self.lanes:
                mine = [item for item in items if lane in item[0].lanes]
                if mine and not self.failure:
                    self._write_lane(lane, mine)

    def _write_lane(self, lane, items):
        """per_run: into the lane's open run files (`_deliver`)."""
        self._deliver(lane, items, self._write_runs)

    def _write_runs(self, lane, items):
        """per_run: write items into every open run file of the lane."""
        for follow in list(lane.runs) if items else ():
            if self.failure:
                return
            self._write_file(follow.file, items)

    def _follow(self, lane, items):
        """continuous: the lane's runs note their samples (`_deliver`)."""
        self._deliver(lane, items, self._note_runs)

    def _note_runs(self, lane, items):
        for follow in lane.runs:
            self._note_samples(follow, self._session_file, items)

    def _deliver(self, lane, items, into):
        """
        Give a lane's items to into(lane, items); a queued run begins at its first item due.

        The items before a queued run's open time go to the runs open until then, the others
        to it too. Every item is kept for the pre-roll as well (a run that opens later, a plan
        delivered late).
        """
        while lane.queued and items and not self.failure:
            cut = _first_at(items, lane.queued[0].open_ns)
            if cut == len(items):
                break
            into(lane, items[:cut])
            lane.pre_roll.add_many(items[:cut])   # kept too: the queued run's previous sample
            items = items[cut:]
            self._open_queued(lane)
        into(lane, items)
        lane.pre_roll.add_many(items)

    def _write_file(self, file, items):
        """Write items into one file; the runs it holds note their samples (holes)."""
        if file is None or not items:
            return
        channels = file.channels
        self._guard(file, file.bag.write_batch,
                    [(channels[s], t, p, d) for s, t, p, d, _ in items])
        if self.failure:
            return
        if file.run is not None:      # per_run: the run it holds
            lane = file.run.lane
            self._note_samples(file.run, file,
                               [item for item in items if item[0].stamped is lane])
        elif file.lane is None:       # continuous: every lane's runs
            for lane in self.lanes:
                self._follow(lane, [item for item in items if item[0].stamped is lane])

    def _write_one(self, file, topic, log_time, publish_time, data):
        """Write one message into a file (a latched copy, a plan, model parameters)."""
        self._guard(file, file.bag.write_batch,
                    [(file.channels[topic], log_time, publish_time, data)])

    def _record_special(self, topic, data, log_time, publish_time):
        if topic.transient_local:
            topic.latest = (data, log_time, publish_time)
        lane = topic.rate
        if lane is not None:
            lane.rate_hz = model_rate_hz(data) or lane.rate_hz
            for known in lane.known_runs():   # runs opened before them: a grid if none yet
                known.run.set_period(plan_period_ns(known.span, lane.rate_hz))
        if topic.stop is not None:
            self._on_stop(topic.stop, data)
        started = topic.plan is not None and self._on_plan(topic.plan, data, log_time)
        if self.failure:
            return
        if not self._per_run:
            if self._session_file is not None:
                self._write_one(self._session_file, topic, log_time, publish_time, data)
            return
        for lane in topic.lanes:
            if started and lane is topic.plan:
                continue   # its own run's file holds it (a latched copy); no other run's does
            for follow in list(lane.runs):
                if self.failure:
                    return
                self._write_one(follow.file, topic, log_time, publish_time, data)
            if not topic.transient_local:
                lane.pre_roll.add_many([(topic, log_time, publish_time, data, None)])

    def housekeeping(self):
        """Begin the queued runs due, end the runs that are over (per_run: their files); flush."""
        now = None
        for lane in self.lanes:
            if not lane.runs and not lane.queued:
                continue
            now = self._clock_ns() if now is None else now
            # No message opened it (the stream is silent): it opens once every message received
            # before its time is written (the batches lag the clock), so it holds none of them.
            taken_to = now if self._sim_time() else self._taken_to
            while lane.queued and lane.queued[0].open_ns <= taken_to and not self.failure:
                self._open_queued(lane)
            stamped = any(topic.stamped is lane for topic in self.topics)
            for follow in list(lane.runs):
                if self.failure:
                    return
                if not follow.run.over(now, stamped):
                    continue
                why = ('samples lost or the stream stopped' if follow.lost or follow.skipped
                       else 'the stream stopped')
                if self._per_run:
                    self._close_file(follow.file, why)
                else:
                    self._end_follow(follow, why)
            if self.failure:
                return
        for file in self._open_files():
            self._guard(file, file.bag.mcap.flush_if_due, self._flush_lead_s)

    # -- files ---------------------------------------------------------------------------------
    def _open_files(self, topic=None):
        """Return the open files (those that hold topic, if given): session or run files."""
        if not self._per_run:
            return [self._session_file] if self._session_file is not None else []
        lanes = self.lanes if topic is None else topic.lanes
        return [follow.file for lane in lanes for follow in lane.runs]

    def _add_channel(self, file, topic):
        file.lost_at_open[topic] = (topic.lost, topic.rmw_lost)
        file.channels[topic] = self._guard(file, file.bag.add_topic, topic.name,
                                           topic.type_name, topic.profiles, topic.type_hash)

    def _open_file(self, lane, name):
        """Open a bag: the lane's run file (per_run) or the session file (lane None)."""
        opt = self.options
        out_dir = opt.output_dir if lane is None else lane.out_dir
        try:
            bag = self._open_bag(out_dir, name, opt.compression, opt.chunk_size,
                                 opt.max_unflushed_s)
        except OSError as err:
            self._fail(str(out_dir / name), err)
            return None
        file = _File(bag, lane)
        if lane is None:
            self._session_file = file
        self._refresh_losses(self.topics)
        for topic in self.topics:
            if lane is None or lane in topic.lanes:
                self._add_channel(file, topic)
                if self.failure:
                    return None
        self._log.info(f'opened run file {bag.path}')
        return file

    def _detach(self, file):
        """Forget a file that is no longer open: no lane writes into it, its run is over."""
        if file.lane is None:
            if self._session_file is file:
                self._session_file = None
        elif file.run in file.lane.runs:
            file.lane.runs.remove(file.run)

    def _close_file(self, file, why):
        """Finish a file; why: how its run ended if before t_end (see RunReport)."""
        p = CUSTOM_DATA_PREFIX
        lane = file.lane
        if lane is not None:
            report = None if file.run is None else file.run.run.report(why)
            custom = report.custom_data(p) if report is not None else {}
            if self.options.multi:
                custom[p + 'namespace'] = lane.namespace
        else:
            for each in self.lanes:
                for follow in list(each.runs):
                    self._end_follow(follow, why)
            report, custom = None, {p + k: str(v) for k, v in self._session.items()}
            if self.options.multi:
                custom[p + 'namespaces'] = ', '.join(each.namespace for each in self.lanes)
        self._refresh_losses(self.topics)
        custom.update(loss_custom_data(file.channels, file.lost_at_open, self.drain_cut_short))
        self._detach(file)
        bag = file.bag
        try:
            path, count = bag.close(custom)
        except OSError as err:
            bag.abort()
            self._fail(str(bag.path), err)
            return
        self.closed_files.append(str(path))
        self._log.info(f'closed run file {path} ({count} messages)')
        if report is not None:
            self._log_report(report, f'{lane.label}run file {path}')
        summary = loss_summary(path, custom)
        if summary:
            self._log.error(summary)
        self._closed(str(path))

    def close_all(self, why):
        """Finish every open file (the recorder stops); why: how their runs ended."""
        for lane in self.lanes:
            for queued in lane.queued:
                self._log.info(f'{lane.label}plan with t_start {queued.span.t_start} not '
                               f'recorded: {why} before its run began')
            lane.queued.clear()
        for file in self._open_files():
            self._close_file(file, why)

    def _guard(self, file, func, *args):
        """Run an operation on a file; on an OSError stop recording with an error naming it."""
        try:
            return func(*args)
        except OSError as err:
            self._detach(file)
            file.bag.abort()
            self._fail(str(file.bag.path), err)
            return None

    def _fail(self, path, err):
        reason = err.strerror or str(err)
        self.failure = Failure(path, reason)
        self._log.error(f'cannot write {path}: {reason}; recording stopped (earlier files are '
                        'complete)')

    # -- stop ----------------------------------------------------------------------------------
    def give_up(self):
        """Do not wait for the queues at a stop (a second signal): the drain ends at once."""
        self._given_up = True

    def abort(self):
        """End a drain at once (the recorder shuts down)."""
        self._aborted = True

    def drain(self, stop_ns):
        """
        Write what was received up to stop_ns (the stop request); return once caught up.

        Caught up: every topic delivered a message received after the stop, or no queue held
        anything from before it DRAIN_SETTLE_S after the drain began; at most DRAIN_TIMEOUT_S,
        or until give_up() or abort(). Then the messages received before the stop and not
        written are taken and counted (drain_cut_short, in the custom_data of the open files).
        """
        start = self._monotonic()
        caught_up = False
        while not self._aborted and not self._given_up and self.failure is None:
            batch, more = self._take(stop_ns)
            self.write(batch)
            done = {item[1] for item in self._carry if item[0] > stop_ns}
            elapsed = self._monotonic() - start
            if len(done) == len(self.topics) or (
                    not batch and not more and elapsed >= DRAIN_SETTLE_S):
                caught_up = True
                break
            if elapsed >= DRAIN_TIMEOUT_S:
                break
            if not batch:
                self._sleep(0.005)
        if not caught_up and self.failure is None:
            self.drain_cut_short = self._count_unwritten(stop_ns)
            if not self._given_up and self.drain_cut_short:
                self._log.error(
                    f'{self.drain_cut_short} messages received before the stop were not '
                    f'written: the queues were not worked off within {DRAIN_TIMEOUT_S:g} s')
        self._carry = []

    def _count_unwritten(self, stop_ns):
        """Take (without writing) what is queued from before stop_ns; return it and the carry."""
        count = sum(1 for item in self._carry if item[0] <= stop_ns)
        for topic in self.topics:
            taken = self._take_queue(topic, stop_ns, self.options.queue_depth + 1)
            if taken:
                count += sum(1 for item in taken[0] if item[0] <= stop_ns)
        return count
