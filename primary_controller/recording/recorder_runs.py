# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder's runs: a plan message starts or queues one, its samples and holes, its report.

Mixed into `recorder.Recorder` (whose lanes, files, logger, clock and session counts it uses):
a new plan still ahead starts a run of its lane now (from pre_roll_s before the plan message),
or is queued behind the runs open or queued when it starts at or after their end (queued
motions: its run begins pre_roll_s before its t_start); a plan that overlaps them replaces
them. A run notes its samples on the stamp grid (`runs.Run`: holes skipped after a stall or
lost, position jumps; the stream's newest sample before the run, kept by the lane's pre-roll,
bounds a stall that skipped its first samples) and its report is logged at its end
(continuous) or its file's close (per_run). A message of the controller's ~/stops
(`stops.StopRecord`) ends the run of the motion it cut at the stop's rest (`runs.Run.stop`:
"stopped") and drops the runs of the queued motions it withdrew. See docs/recorder.md, "Runs",
"Back-to-back runs" and "Stopped runs".
"""
import bisect

from ..stamps import format_ns
from .cdr import header_stamp_ns, plan_span
from .lanes import bag_name, LaneRun, QueuedRun
from .runs import plan_period_ns
from .stops import stop_message


def _stamped_by(lane):
    """Return wanted(item): True for the items (topic, log_time, ...) of the lane's stamp topic."""
    return lambda item: item[0].stamped is lane


class LaneRuns:
    """The run-following half of the recorder's core (see the module docstring)."""

    def _note_samples(self, follow, file, items):
        """Note a run's (`LaneRun`) samples, items (topic, log_time, publish_time, data, seq)."""
        if not items:
            return
        received = [item[1] for item in items] if self._receive_times else None
        # Sequence numbers are per publisher: they say what was published only with one.
        sequence = [item[4] if item[0].publishers == 1 else None for item in items]
        holes = follow.run.note_samples([item[3] for item in items], received, sequence)
        if holes:
            self._note_holes(follow, file, holes)

    def _note_holes(self, follow, file, holes):
        """Count the holes a run's samples revealed; log them (one line a second per kind)."""
        lane = follow.lane
        where = f'of {lane.stamp_topic} in the run of {file.bag.path}'
        for hole in holes:
            t = f't = {hole.first * follow.run.period_ns / 1e9:.3f} s'
            if hole.skipped:
                follow.skipped += hole.count
                self._log_loss(('skipped', lane.namespace),
                               f'the stream skipped {hole.count} samples {where} after a stall '
                               f'of {hole.stall_ns / 1e6:.0f} ms (samples {hole.span} from {t}; '
                               f'{follow.skipped} skipped in the run so far)')
            else:
                follow.lost += hole.count
                self._log_loss(('samples', lane.namespace),
                               f'lost {hole.count} samples {where} (samples {hole.span} from '
                               f'{t}; {follow.lost} lost in the run so far)')

    def _on_plan(self, lane, data, log_time):
        """
        Start or queue a run of the lane at a plan message if it is a new one still ahead.

        Or one delivered late whose samples were kept meanwhile (late_plan_s). Returns True if
        the message starts a run (this message is then in that run's file only).

        With no run of the lane open or queued, the run begins now, from pre_roll_s before the
        plan message (before t_start if it came later). A plan that starts at or after the end
        of every run open or queued (a queued motion, or one sent while the last run's tail is
        recorded) leaves them alone: its run begins pre_roll_s before its t_start (now, with the
        messages kept since then, if that is past); the runs overlap by the tail of one and the
        pre-roll of the next (per_run: two files open). A plan that overlaps one of them
        replaces them all (the controller was restarted): the open runs end ('a new plan
        arrived'), the queued ones are dropped with a WARN.
        """
        try:
            span = plan_span(data)
        except (ValueError, IndexError, UnicodeDecodeError) as err:
            # A plan topic of another type: keep recording, no runs.
            if lane.plan_topic not in self._said:
                self._said.add(lane.plan_topic)
                self._log.warning(f'cannot read {lane.plan_topic} as nav_msgs/Path: {err}')
            return False
        if span.t_start in lane.withdrawn:
            self._log.info(f'{lane.label}plan with t_start {span.t_start} withdrawn by a stop '
                           'before it came: not recorded')
            return False
        run, note = lane.splitter.new_run(span, self._clock_ns(),
                                          plan_period_ns(span, lane.rate_hz),
                                          lane.pre_roll.kept_from())
        if run is None:
            if note:
                self._log.info(lane.label + note)
            return False
        if note:
            self._log.warning(lane.label + note)
        known = lane.known_runs()
        if any(span.t_start < other.span.t_end and other.span.t_start < span.t_end
               for other in known):
            self._replace_runs(lane, span)
            known = []
        latched = self._latched(lane)
        if not known:
            return self._start_run(lane, run, span, log_time, latched,
                                   *lane.pre_roll.take_with_previous(
                                       log_time, span.t_start, _stamped_by(lane)))
        open_ns = span.t_start - lane.pre_roll.before_ns
        if open_ns > log_time:
            bisect.insort(lane.queued, QueuedRun(run, span, log_time, latched, open_ns),
                          key=lambda queued: queued.span.t_start)
            return True
        return self._start_run(lane, run, span, log_time, latched,
                               *lane.pre_roll.take_with_previous(
                                   span.t_start, span.t_start, _stamped_by(lane)))

    def _on_stop(self, lane, data):
        """
        Take a message of the lane's ~/stops: the run it cut ends at rest, withdrawn ones go.

        The run whose plan starts at the stop's t_start_ns now ends at its rest_ns (closed
        run_tail_s later; `runs.Run.stop`); the runs of the withdrawn motions are dropped with
        an INFO line (one whose pre-roll began: its file is closed, incomplete). Idempotent (a
        latched copy again changes nothing).
        """
        record = stop_message(data)
        if record is None:
            if lane.stop_topic not in self._said:
                self._said.add(lane.stop_topic)
                self._log.warning(f'cannot read {lane.stop_topic} as a stop record (YAML)')
            return
        at = f'{format_ns(record.cut_ns)} s' if record.cut else 'rest'
        for follow in lane.runs if record.cut else ():
            run = follow.run
            if follow.span.t_start == record.t_start_ns and run.stopped_at is None:
                run.stop(record.cut_ns, record.rest_ns, record.rest_ns + lane.splitter.tail_ns)
                self._log.info(f'{lane.label}plan with t_start {record.t_start_ns} stopped at '
                               f'{at}: its run ends at rest at {format_ns(record.rest_ns)} s')
        gone = set(record.withdrawn) - lane.withdrawn
        lane.withdrawn |= gone
        for queued in [q for q in lane.queued if q.span.t_start in gone]:
            lane.queued.remove(queued)
            self._log.info(f'{lane.label}plan with t_start {queued.span.t_start} withdrawn by a '
                           f'stop at {at}: not recorded')
        for follow in [f for f in lane.runs if f.span.t_start in gone]:
            self._log.info(f'{lane.label}plan with t_start {follow.span.t_start} withdrawn by a '
                           f'stop at {at}: its run ends now')
            if self._per_run:
                self._close_file(follow.file, f'withdrawn by a stop at {at}')
            else:
                lane.runs.remove(follow)
            if self.failure:
                return

    def _latched(self, lane):
        """Return {Topic: (data, log_time, publish_time)}: the lane's latched topics' latest."""
        return {topic: topic.latest for topic in self.topics
                if topic.transient_local and topic.latest is not None and lane in topic.lanes}

    def _replace_runs(self, lane, span):
        """End the open runs of the lane and drop its queued ones: an overlapping plan came."""
        for queued in lane.queued:
            self._log.warning(f'{lane.label}plan with t_start {queued.span.t_start} not '
                              f'recorded: a plan that overlaps it (t_start {span.t_start}) '
                              'arrived before its run began')
        lane.queued.clear()
        for follow in list(lane.runs):
            if self._per_run:
                self._close_file(follow.file, 'a new plan arrived')
            else:
                self._end_follow(follow, 'a new plan arrived')
            if self.failure:
                return

    def _open_queued(self, lane):
        """Begin the lane's first queued run (its pre-roll begins)."""
        queued = lane.queued.pop(0)
        self._start_run(lane, queued.run, queued.span, queued.log_time, queued.latched, [],
                        lane.pre_roll.newest(_stamped_by(lane)))

    def _start_run(self, lane, run, span, log_time, latched, kept, previous=None):
        """
        Follow a run of the lane from now on; True if it began.

        per_run: its file opens with the latched copies (latched, else the topics' latest,
        logged at log_time: the plan's acceptance), then the messages kept (kept: items of the
        pre-roll). continuous: the session file holds them already; the run notes the samples.
        previous: the lane's newest stamp-topic item before the run (not in it), if any: the
        run's `runs.Run.note_previous` (a stall that skipped its first samples is seen).
        """
        follow = LaneRun(lane, run, span)
        if previous is not None:
            run.note_previous(header_stamp_ns(previous[3]),
                              previous[1] if self._receive_times else None,
                              previous[4] if previous[0].publishers == 1 else None)
        if not self._per_run:
            lane.runs.append(follow)
            self._note_samples(follow, self._session_file,
                               [item for item in kept if item[0].stamped is lane])
            return True
        file = self._open_file(lane, bag_name('run', span.t_start))
        if file is None:
            return False
        file.run, follow.file = follow, file
        lane.runs.append(follow)
        for topic in self.topics:
            copy = latched.get(topic, topic.latest) if topic.transient_local else None
            if copy is not None and topic in file.channels:
                self._write_one(file, topic, log_time, copy[2], copy[0])
                if self.failure:
                    return True
        # Samples that arrived before the plan message (the stream may start first).
        self._write_file(file, kept)
        return True

    def _log_report(self, report, where):
        """INFO if complete or stopped, WARN if incomplete, ERROR if failed; ERROR: holes."""
        # One call site per severity: rclpy's logger refuses a call site whose severity changes.
        text = f'{where} {report.describe()}'
        if report.state in ('complete', 'stopped'):
            self._log.info(text)
        elif report.state == 'incomplete':
            self._log.warning(text)
        else:
            self._log.error(text)
        if report.lost:
            self._log.error(f'{where}: {report.describe_lost()}')

    def _end_follow(self, follow, why):
        """continuous: a run ended; log its report and add it to the session's."""
        lane = follow.lane
        if follow in lane.runs:
            lane.runs.remove(follow)
        report = follow.run.report(why)
        session = self._session
        session['runs'] += 1
        session['runs_incomplete'] += not report.complete
        session['runs_failed'] += report.state == 'failed'
        session['samples_lost'] += report.lost - report.skipped
        session['samples_skipped'] += report.skipped
        file = self._session_file
        self._log_report(report, f'{lane.label}run of t_start {report.t_start} in {file.bag.path}'
                         if file is not None else f'{lane.label}run of t_start {report.t_start}')
