"""A rosbag2-layout MCAP bag writer (ROS-free), on :class:`fourbar_rig.bag.mcap_chunks.McapChunkWriter`.

What it writes follows rosbag2's MCAP storage plugin (rosbag2 ``rosbag2_storage_mcap/src/
mcap_storage.cpp``, ``create_topic``/``write``/``update_metadata``) and ``SequentialWriter``:

* a bag directory ``<bag>/`` holding ``<bag>_0.mcap``, ``<bag>_1.mcap``... and ``metadata.yaml``;
* header profile ``ros2``; one schema per type named ``pkg/msg/Type``, encoding ``ros2msg``, text
  from :func:`fourbar_rig.bag.msgdefs.message_definition`; one channel per topic, message encoding
  ``cdr``, metadata ``offered_qos_profiles`` (integer enums) and ``topic_type_hash``;
* messages as the raw CDR bytes given, ``log_time`` = receive time, ``publish_time`` = send time,
  one at a time (:meth:`BagWriter.write`) or a topic's batch at once (:meth:`BagWriter.write_batch`,
  the recorder's take loop: records built with numpy, ~1 us a message against ~13 us through
  ``mcap.writer.Writer.add_message``, which wrote them before);
* chunked (zstd by default, lz4 or none), with message indexes, chunk indexes, statistics and
  summary offsets; before the summary a ``rosbag2`` metadata record whose ``serialized_metadata``
  is the bag metadata, as rosbag2 (Jazzy and later) writes on closing a file;
* a split before the message that would make the file longer than ``max_bag_size`` bytes (the
  size grows chunk by chunk) or span more than ``max_bag_duration_ns``; each new file repeats the
  schemas, channels and the rig metadata record.

Beyond rosbag2, ``add_rig_metadata`` writes an MCAP ``Metadata`` record named ``fourbar_rig``
(the rig configuration, software version, run parameters), at once, so a killed recording keeps it.

The file is written unbuffered, chunk by chunk: a process killed mid-recording leaves every
completed chunk on disk (see :mod:`fourbar_rig.bag.recover`). A failed write (disk full) truncates
the file back to the last complete record, closes it with a summary where space allows, writes
``metadata.yaml`` and raises :class:`BagError`; everything written before is kept.
"""
import errno
import os
import threading
from collections.abc import Sequence
from typing import Literal

import numpy as np
from mcap.writer import CompressionType

from fourbar_rig.bag.identity import LIBRARY, RESERVE_BYTES, RESERVE_NAME, RIG_METADATA_NAME
from fourbar_rig.bag.mcap_chunks import McapChunkWriter
from fourbar_rig.bag.recover import recover
from fourbar_rig.bag.sink import FileSink, WriteFailed
from fourbar_rig.bag.metadata_yaml import bag_metadata, dump_yaml, metadata_yaml, qos_profiles_yaml
from fourbar_rig.errors import BagError
from fourbar_rig.bag.msgdefs import message_definition, type_hash as default_type_hash

__all__ = ['BagWriter', 'COMPRESSIONS', 'DEFAULT_CHUNK_SIZE', 'LIBRARY', 'RIG_METADATA_NAME',
           'MIN_SPLIT_SIZE']

COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}
DEFAULT_CHUNK_SIZE = 768 * 1024     # bytes, libmcap's DefaultChunkSize that rosbag2 uses
MIN_SPLIT_SIZE = 1024               # bytes, MCAPStorage::get_minimum_split_file_size()
# rosbag2 leaves libmcap's 'libmcap <version>'; ours (identity.LIBRARY) names both writers.


class BagWriter:
    """Write a rosbag2 MCAP bag directory. Use as a context manager, or call :meth:`close`.

    bag_dir : str
        Directory to create (or an existing empty one). Files are ``<name>_<i>.mcap``.
    compression : {'zstd', 'lz4', 'none'}
    chunk_size : int
        Uncompressed chunk size [bytes] after which a chunk is compressed and written.
    max_bag_size : int
        Split when the current file exceeds this size [bytes]; 0 = never, else >= 1024.
    max_bag_duration_ns : int
        Split when a message's log time is more than this after the file's first [ns]; 0 = never.
    ros_distro : str or None
        ``ros_distro`` of the metadata; None = ``$ROS_DISTRO`` or '' (as rosbag2).
    metadata_version : {8, 9}
        Version of ``metadata.yaml``; 8 (default) is read by Humble, Jazzy and Kilted alike.
    reserve_bytes : int
        Disk space [bytes] held in a hidden file while recording and freed when a write fails
        for lack of space, so the summary and metadata.yaml can still be written.
    """

    def __init__(self, bag_dir: str | os.PathLike[str], compression: str = 'zstd',
                 chunk_size: int = DEFAULT_CHUNK_SIZE, max_bag_size: int = 0,
                 max_bag_duration_ns: int = 0, ros_distro: str | None = None,
                 metadata_version: int = 8, custom_data: dict[str, str] | None = None,
                 reserve_bytes: int = RESERVE_BYTES) -> None:
        if compression not in COMPRESSIONS:
            raise BagError(f"compression {compression!r} is not one of {sorted(COMPRESSIONS)}")
        if int(chunk_size) < 1:
            raise BagError(f'chunk_size {chunk_size} must be at least 1 byte')
        if max_bag_size and int(max_bag_size) < MIN_SPLIT_SIZE:
            raise BagError(f'max_bag_size {max_bag_size} must be 0 (no split) or at least '
                           f'{MIN_SPLIT_SIZE} bytes')
        if int(max_bag_duration_ns) < 0:
            raise BagError(f'max_bag_duration {max_bag_duration_ns} ns must be >= 0')
        if not 0 <= int(reserve_bytes) <= 64 << 20:
            raise BagError(f'reserve_bytes {reserve_bytes} must be in [0, {64 << 20}]')
        if metadata_version not in (8, 9):
            raise BagError(f'metadata_version {metadata_version} must be 8 or 9')
        self.bag_dir = os.path.abspath(bag_dir)
        self.name = os.path.basename(self.bag_dir.rstrip(os.sep))
        self.compression = compression
        self.chunk_size = int(chunk_size)
        self.max_bag_size = int(max_bag_size)
        self.max_bag_duration_ns = int(max_bag_duration_ns)
        self.ros_distro = os.environ.get('ROS_DISTRO', '') if ros_distro is None else ros_distro
        self.metadata_version = metadata_version
        self.custom_data = dict(custom_data or {})
        self._lock = threading.RLock()
        self._topics: dict[str, dict] = {}   # topic -> dict(type, qos, hash, count)
        self._files: list[dict] = []         # dicts: path, starting_time_ns, duration_ns, message_count
        self._rig: dict[str, str] = {}
        self._failed: str | None = None
        self._closed = False
        self.reserve_bytes = int(reserve_bytes)
        self._reserve = os.path.join(self.bag_dir, RESERVE_NAME)
        self._make_dir()
        self._open_file()

    # -- public API -------------------------------------------------------------------------
    @property
    def files(self) -> list[str]:
        """Absolute paths of the files written so far (the last one is open)."""
        return [os.path.join(self.bag_dir, f['path']) for f in self._files]

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def failed(self) -> str | None:
        """None, or the reason the last write failed (the bag is then closed)."""
        return self._failed

    @property
    def message_count(self) -> int:
        return sum(f['message_count'] for f in self._files)

    @property
    def topic_counts(self) -> dict[str, int]:
        return {t: d['count'] for t, d in self._topics.items()}

    @property
    def bytes_written(self) -> int:
        """Bytes in the closed files plus the open one so far."""
        return self._closed_bytes + (self._sink.tell() if not self._closed else 0)

    def add_topic(self, topic: str, msg_type: str, offered_qos_profiles: Sequence[dict] = (),
                  type_hash: str | None = None) -> None:
        """Declare a topic; QoS as dicts like ``bag_yaml.DEFAULT_QOS``; hash '' if unknown."""
        with self._lock:
            self._check_open()
            if topic in self._topics:
                return
            th = default_type_hash(msg_type) if type_hash is None else type_hash
            self._topics[topic] = {'type': msg_type, 'qos': list(offered_qos_profiles),
                                   'hash': th, 'count': 0}
            self._guard(self._register, topic)

    def has_topic(self, topic: str) -> bool:
        return topic in self._topics

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None,
              sequence: int = 0) -> None:
        """Append one message (raw CDR ``data``) with its receive and send times [ns]."""
        with self._lock:
            self._check_writable(topic)
            cur = self._split_if_due(log_time_ns)
            pub = log_time_ns if publish_time_ns is None else publish_time_ns
            self._guard(self._writer.add_message, self._channels[topic], int(log_time_ns),
                        data, int(pub), int(sequence) & 0xFFFFFFFF)
            self._count(cur, topic, log_time_ns, log_time_ns, 1)

    def write_batch(self, topic: str, datas: Sequence[bytes], log_times_ns: Sequence[int],
                    publish_times_ns: Sequence[int], sequences: Sequence[int]) -> None:
        """Append messages of one topic, in this order (raw CDR ``datas``; receive and send
        times [ns] and sequence numbers, one each a message)."""
        n = len(datas)
        if n == 0:
            return
        with self._lock:
            self._check_writable(topic)
            log = np.asarray(log_times_ns, np.int64)
            if self.max_bag_duration_ns and self._due_split(int(log.max())):
                for i in range(n):      # split exactly where a message would: one at a time
                    self.write(topic, datas[i], int(log[i]), int(publish_times_ns[i]),
                               int(sequences[i]))           # (a split is rare)
                return
            cur = self._split_if_due(int(log.max()))
            self._guard(self._writer.add_messages, self._channels[topic], log, datas,
                        publish_times_ns, np.asarray(sequences, np.int64) & 0xFFFFFFFF)
            self._count(cur, topic, int(log.min()), int(log.max()), n)

    def _due_split(self, newest_log_ns: int) -> bool:
        """Whether a message received at ``newest_log_ns`` [ns] starts the next split file:
        the current one holds messages and would outlast max_bag_duration or has outgrown
        max_bag_size."""
        cur = self._files[-1]
        return bool(cur['message_count']) and bool(
            (self.max_bag_duration_ns and
             newest_log_ns - cur['starting_time_ns'] > self.max_bag_duration_ns) or
            (self.max_bag_size and self._sink.tell() > self.max_bag_size))

    def _check_writable(self, topic: str) -> None:
        """A closed writer or a topic not added is a BagError."""
        self._check_open()
        if topic not in self._topics:
            raise BagError(f'topic {topic!r} was not added to the bag before writing')

    def _split_if_due(self, newest_log_ns: int) -> dict:
        """The file entry that takes messages up to ``newest_log_ns`` [ns], splitting first
        when due."""
        if self._due_split(newest_log_ns):
            self._guard(self._split)
        return self._files[-1]

    def _count(self, cur: dict, topic: str, lo: int, hi: int, n: int) -> None:
        """Account ``n`` messages of ``topic`` received in [lo, hi] [ns] to file entry ``cur``."""
        if cur['message_count'] == 0:
            cur['starting_time_ns'], self._file_end = lo, hi
        else:
            cur['starting_time_ns'] = min(cur['starting_time_ns'], lo)
            self._file_end = max(self._file_end, hi)
        cur['duration_ns'] = self._file_end - cur['starting_time_ns']
        cur['message_count'] += n
        self._topics[topic]['count'] += n

    def add_rig_metadata(self, data: dict[str, str]) -> None:
        """Merge ``data`` (str -> str) into the ``fourbar_rig`` metadata record; write it now."""
        bad = {k: v for k, v in dict(data).items()
               if not isinstance(k, str) or not isinstance(v, str)}
        if bad:
            raise BagError(f'rig metadata must map str to str; bad entries: '
                           f'{sorted(map(repr, bad))}')
        with self._lock:
            self._check_open()
            self._rig.update(data)
            self._guard(self._writer.add_metadata, RIG_METADATA_NAME, dict(self._rig))

    def flush(self) -> None:
        """Close the chunk in progress and write it now (bounds what a kill can lose)."""
        with self._lock:
            if not self._closed and self._failed is None:
                self._guard(self._writer.flush)

    def close(self) -> None:
        """Finish the open file (summary, indexes, ``rosbag2`` record) and write metadata.yaml."""
        with self._lock:
            if self._closed:
                return
            if self._failed is None:
                self._guard(self._finish_file)
            self._closed = True
            self._write_metadata_yaml()
            self._free_reserve()

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc: object) -> Literal[False]:
        try:
            self.close()
        except BagError:
            if exc[0] is None:
                raise
        return False

    # -- internals --------------------------------------------------------------------------
    def _make_dir(self):
        try:
            if os.path.isdir(self.bag_dir) and os.listdir(self.bag_dir):
                raise BagError(f'bag directory {self.bag_dir} already exists and is not empty')
            os.makedirs(self.bag_dir, exist_ok=True)
            with open(self._reserve, 'wb') as f:    # also proves the directory writable
                if self.reserve_bytes:
                    os.posix_fallocate(f.fileno(), 0, self.reserve_bytes)
        except OSError as exc:
            self._free_reserve()     # a failed fallocate may leave blocks allocated
            if exc.errno in (errno.ENOSPC, errno.EDQUOT):
                raise BagError(f'no room for a bag in {self.bag_dir}: less than '
                               f'{self.reserve_bytes} bytes free') from None
            raise BagError(f'cannot create bag directory {self.bag_dir}: {exc.strerror}') from None
        self._closed_bytes = 0

    def _open_file(self):
        rel = f'{self.name}_{len(self._files)}.mcap'
        path = os.path.join(self.bag_dir, rel)
        try:
            self._sink = FileSink(path)
        except OSError as exc:
            raise BagError(f'cannot open {path} for writing: {exc.strerror}') from None
        self._files.append({'path': rel, 'starting_time_ns': 0, 'duration_ns': 0,
                            'message_count': 0})
        self._file_end = 0
        self._writer = McapChunkWriter(self._sink, chunk_size=self.chunk_size,
                                       compression=self.compression)
        self._schemas = {}
        self._channels = {}
        self._guard(self._writer.start, 'ros2', LIBRARY)
        for topic in self._topics:
            self._guard(self._register, topic)
        if self._rig:
            self._guard(self._writer.add_metadata, RIG_METADATA_NAME, dict(self._rig))

    def _register(self, topic):
        info = self._topics[topic]
        msg_type = info['type']
        if msg_type not in self._schemas:
            encoding, text = message_definition(msg_type)
            self._schemas[msg_type] = self._writer.register_schema(
                msg_type, encoding, text.encode('utf-8'))
        self._channels[topic] = self._writer.register_channel(
            topic, 'cdr', self._schemas[msg_type],
            {'offered_qos_profiles': qos_profiles_yaml(info['qos']),
             'topic_type_hash': info['hash']})

    def _metadata_node(self):
        topics = [{'name': t, 'type': d['type'], 'offered_qos_profiles': d['qos'],
                   'type_description_hash': d['hash'], 'message_count': d['count']}
                  for t, d in self._topics.items()]
        return bag_metadata(self._files, topics, self.ros_distro, self.custom_data,
                            self.metadata_version)

    def _finish_file(self):
        self._writer.add_metadata('rosbag2', {'serialized_metadata':
                                              dump_yaml(self._metadata_node())})
        self._writer.finish()
        self._closed_bytes += self._sink.tell()
        self._sink.close()

    def _split(self):
        self._finish_file()
        self._open_file()

    def _write_metadata_yaml(self):
        path = os.path.join(self.bag_dir, 'metadata.yaml')
        try:
            with open(path, 'w', encoding='utf-8') as f:
                f.write(metadata_yaml(self._metadata_node()))
        except OSError as exc:
            raise BagError(f'cannot write {path}: {exc.strerror}') from None

    def _free_reserve(self):
        try:
            os.remove(self._reserve)
        except OSError:
            pass

    def _check_open(self):
        if self._failed is not None:
            raise BagError(f'bag {self.bag_dir} stopped after a failed write: {self._failed}')
        if self._closed:
            raise BagError(f'bag {self.bag_dir} is closed')

    def _guard(self, fn, *args):
        try:
            return fn(*args)
        except WriteFailed as exc:
            self._fail(exc.cause)

    def _fail(self, cause):
        """A write failed (disk full...): keep what is on disk, close it readable, raise."""
        self._failed = cause.strerror or str(cause)
        self._sink.close()
        self._closed = True
        self._free_reserve()
        what = 'the disk is full' if cause.errno in (errno.ENOSPC, errno.EDQUOT) else self._failed
        try:
            kept = recover(self.bag_dir, ros_distro=self.ros_distro)['message_count']
            note = f'kept {kept} messages up to the last complete chunk'
        except BagError as exc:
            note = f'could not close it readable ({exc}); run `fourbar-rig bag recover` later'
        raise BagError(f'writing {self._sink.path} failed: {what}; recording stopped, {note}')
