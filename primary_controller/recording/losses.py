# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder's losses: publication-sequence gaps, the ERROR lines, the counts of a file.

No rclpy. Nothing is lost silently: a gap in a topic's publication sequence numbers is counted
(`SequenceCheck`), every loss is logged as an ERROR at most once per second and kind with the
totals in it (`LossLog`), and a file's custom_data holds what was lost while it was open
(`loss_custom_data`). See docs/recorder.md, Losses.
"""
import time

CUSTOM_DATA_PREFIX = 'primary_controller.'   # keys of ours in BagMetadata custom_data
LOSS_LOG_PERIOD_S = 1.0   # at most one ERROR line per second and kind of loss (totals in each)


class LossLog:
    """ERROR lines of losses, at most one per LOSS_LOG_PERIOD_S and kind (monotonic s)."""

    def __init__(self, error, monotonic=time.monotonic):
        self._error = error
        self._monotonic = monotonic
        self._last = {}          # kind -> monotonic time of its last line

    def __call__(self, kind, text):
        """Log text as an ERROR unless a line of this kind was logged less than 1 s ago."""
        now = self._monotonic()
        if now - self._last.get(kind, -LOSS_LOG_PERIOD_S) < LOSS_LOG_PERIOD_S:
            return
        self._last[kind] = now
        self._error(text)


def sequence_gaps(topic, sequence, publishers):
    """
    Return (messages lost, first gap (first, last) or None) of a take of a topic.

    sequence: the publication sequence numbers taken, in take order; publishers: matched
    publishers after the take (so every publisher of a message taken is counted). Checked only
    while the topic has one publisher (sequence numbers are per publisher); a number not above
    the last one is a new publisher (restart): a fresh start. Updates topic.last_seq and
    topic.publishers (a `recorder.Topic`).
    """
    single = publishers == 1 and topic.publishers == 1
    topic.publishers = publishers
    last, gaps, first_gap = topic.last_seq, 0, None
    for seq in sequence:
        if seq is None or seq <= 0:   # the rmw gives no sequence numbers
            topic.last_seq = None
            return 0, None
        if single and last is not None and seq > last + 1:
            gaps += seq - last - 1
            first_gap = first_gap or (last + 1, seq - 1)
        last = seq
    topic.last_seq = last
    return gaps, first_gap


def loss_custom_data(channels, lost_at_open, not_written_at_stop=None):
    """
    Return the custom_data entries of the messages lost while a file was open (str -> str).

    channels: the `recorder.Topic`s of the file; lost_at_open[topic]: its (lost, rmw_lost) when
    the file got it; not_written_at_stop: messages of a stop drain cut short (None: not cut).
    """
    p = CUSTOM_DATA_PREFIX
    lost, rmw = {}, {}
    for topic in channels:
        lost_then, rmw_then = lost_at_open[topic]
        lost[topic.name] = topic.lost - lost_then
        rmw[topic.name] = topic.rmw_lost - rmw_then
    data = {
        p + 'messages_lost': str(sum(lost.values())),
        p + 'messages_lost_by_topic': ', '.join(f'{t}: {n}' for t, n in lost.items() if n),
        p + 'rmw_messages_lost': str(sum(rmw.values())),
    }
    if not_written_at_stop:
        data[p + 'messages_not_written_at_stop'] = str(not_written_at_stop)
    return data


def loss_summary(path, custom):
    """Return the ERROR line of a closed file's losses, or '' when nothing was lost."""
    p = CUSTOM_DATA_PREFIX
    if custom[p + 'messages_lost'] == '0' and custom[p + 'rmw_messages_lost'] == '0':
        return ''
    return (f'{path}: {custom[p + "messages_lost"]} messages lost before they were taken '
            f'({custom[p + "messages_lost_by_topic"] or "-"}); rmw reported '
            f'{custom[p + "rmw_messages_lost"]} lost')
