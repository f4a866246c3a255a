# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
An MCAP file whose data on disk is never older than a bound: `mcap.writer.Writer` + fsync.

The records, chunks, compression, CRCs, indexes and summary are `mcap.writer.Writer`'s (the
PyPI `mcap` package, the MCAP project's own Python writer). What it lacks is a bound on the age
of data not yet on disk: here the open chunk is closed (`Writer.flush()`), the file flushed and
fsync'ed once its oldest message is older than `max_unflushed_s`, or as soon as the writer
closes a full chunk (`chunk_size`), so a SIGKILL or a power loss loses at most that much.
Schema and channel records go into the chunk being filled (as libmcap does), so every chunk
that reached the disk is readable by `recover`.

`add_messages` (the recorder's path) writes a batch with `Writer.add_message` and runs the
chunk and flush checks once per batch. Writing the records into the Writer's open chunk
directly would save ~4 us per message (~1 % of a core at the 1 kHz stream) but depends on
mcap's private internals: not done.
"""
import collections
import operator
import os
import time
from pathlib import Path

from mcap.writer import CompressionType, Writer

DEFAULT_CHUNK_SIZE = 768 * 1024   # mcap::DefaultChunkSize, the rosbag2 default
COMPRESSIONS = ('zstd', 'lz4', 'none')
_COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE, '': CompressionType.NONE}


_CHANNEL_ID, _LOG_TIME = operator.itemgetter(0), operator.itemgetter(1)


class BoundedMcapWriter:
    """Chunked, compressed, indexed MCAP file; see the module docstring for the bound."""

    def __init__(self, path, compression='zstd', chunk_size=DEFAULT_CHUNK_SIZE,
                 max_unflushed_s=0.5, profile='', library='', fsync=True, clock=time.monotonic):
        if compression not in _COMPRESSION:
            raise ValueError(f'unknown compression {compression!r} (expected one of '
                             f'{COMPRESSIONS})')
        self.path = Path(path)
        self.max_unflushed_s = float(max_unflushed_s)
        self._fsync = fsync
        self._clock = clock
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o644)
        self._file = os.fdopen(fd, 'wb')
        self._writer = Writer(self._file, chunk_size=int(chunk_size),
                              compression=_COMPRESSION[compression], enable_data_crcs=True)
        self._writer.start(profile=profile, library=library)
        self._sequences = {}
        self._oldest = None           # clock() when the open chunk got its first message
        self.channel_message_counts = collections.Counter()
        self.message_count = 0
        self.message_start_time = 0
        self.message_end_time = 0
        self._closed = False
        self._sync()

    def add_schema(self, name, encoding, data):
        """Register a schema; returns its id."""
        return self._writer.register_schema(name, encoding, bytes(data))

    def add_channel(self, topic, message_encoding, schema_id, metadata):
        """Register a channel; returns its id."""
        channel_id = self._writer.register_channel(topic, message_encoding, schema_id,
                                                   dict(metadata))
        self._sequences[channel_id] = 0
        return channel_id

    def add_message(self, channel_id, log_time, publish_time, data, sequence=None):
        """Append one message; a chunk the writer closes (full) goes to disk at once."""
        if sequence is None:
            sequence = self._sequences[channel_id] = self._sequences[channel_id] + 1
        before = self._file.tell()
        self._writer.add_message(channel_id, log_time, data, publish_time,
                                 sequence & 0xFFFFFFFF)
        self._count(((channel_id, log_time),))
        self._after_write(before, None)

    def add_messages(self, messages):
        """
        Append messages [(channel_id, log_time, publish_time, data)] in one call.

        The records add_message would write one by one (sequence = per-channel counter); the
        chunk and flush checks run once for the batch.
        """
        if not messages:
            return
        before = self._file.tell()
        sequences, add = self._sequences, self._writer.add_message
        for channel_id, log_time, publish_time, data in messages:
            sequence = sequences[channel_id] = sequences[channel_id] + 1
            add(channel_id, log_time, data, publish_time, sequence & 0xFFFFFFFF)
        self._count(messages)
        # After a chunk written mid-batch, the batch's later messages are in the open one.
        self._after_write(before, self._clock())

    def _count(self, messages):
        """Count messages written (tuples starting with channel_id, log_time) and their times."""
        times = list(map(_LOG_TIME, messages))
        if self.message_count == 0:
            self.message_start_time, self.message_end_time = min(times), max(times)
        else:
            self.message_start_time = min(self.message_start_time, min(times))
            self.message_end_time = max(self.message_end_time, max(times))
        self.message_count += len(times)
        self.channel_message_counts.update(map(_CHANNEL_ID, messages))

    def _after_write(self, offset_before, open_since):
        if self._file.tell() != offset_before:   # a full chunk was written: sync it now
            self._oldest = open_since
            self._sync()
        elif self._oldest is None:
            self._oldest = self._clock()
        else:
            self.flush_if_due()

    def add_metadata(self, name, metadata):
        """Write a Metadata record (outside chunks)."""
        self._writer.add_metadata(name, dict(metadata))

    def add_attachment(self, log_time, create_time, name, media_type, data):
        """Write an Attachment record (outside chunks)."""
        self._writer.add_attachment(create_time, log_time, name, media_type, bytes(data))

    @property
    def unflushed_age(self):
        """Seconds since the oldest message of the open chunk was added (0 if none)."""
        return 0.0 if self._oldest is None else self._clock() - self._oldest

    def flush_if_due(self, lead_s=0.0):
        """Close the open chunk if its oldest message would exceed the bound within lead_s."""
        if self._oldest is not None and self.unflushed_age + lead_s >= self.max_unflushed_s:
            self.flush()
            return True
        return False

    def flush(self):
        """Write the open chunk and its indexes, flush and fsync the file."""
        self._writer.flush()
        self._oldest = None
        self._sync()

    def finish(self):
        """Write the last chunk, the summary and the footer; fsync and close the file."""
        if self._closed:
            return
        self._writer.finish()
        self._sync()
        self._file.close()
        self._closed = True

    def abort(self):
        """Close the file without a summary (what reached the disk stays recoverable)."""
        if not self._closed:
            self._closed = True
            try:
                self._file.close()
            except OSError:
                pass

    def _sync(self):
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())
