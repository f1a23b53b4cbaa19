# Copyright 2026 The brightvo authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
ROS 2 bag reading and writing without ROS, on rosbags with the ROS 2 Jazzy type store.

Both storage formats: a rosbag2 directory (``metadata.yaml`` + ``.mcap`` or ``.db3``) or a
bare ``.mcap`` / ``.db3`` file. The reader yields core types in bag time order across topics,
streaming; the writer produces its output atomically (complete, or nothing).
"""

from dataclasses import dataclass, field
import logging
from pathlib import Path
import shutil

from brightvo_core.datasets.mcap_scan import TruncatedMcap
from brightvo_core.datasets.messages import DECODERS, MessageEncoder
from brightvo_core.errors import DatasetError
from brightvo_core.fileio import atomic_output
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer, WriterError
from rosbags.typesys import get_typestore, Stores

LOG = logging.getLogger(__name__)
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
_SINGLE_FILE_SUFFIXES = {'.mcap': 'mcap', '.db3': 'sqlite3'}
_ZERO = QosTime(sec=0, nsec=0)
# What /tf_static publishers offer, so `ros2 bag play` republishes it latched.
LATCHED_QOS = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
                  _ZERO, _ZERO, QosLiveliness.AUTOMATIC, _ZERO, False)


def jazzy_typestore():
    """Return the shared ROS 2 Jazzy type store (built once: that takes a while)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


_TYPESTORE = None
REORDER_TOLERANCE_NS = 500_000_000
_CUT_SHORT_WARNED = set()  # (path, size) of each cut-short bag warned about


@dataclass(frozen=True)
class BagMessage:
    """One decoded message: topic, type, bag (log) time and the core value."""

    topic: str
    msgtype: str
    log_t_ns: int
    value: object


@dataclass
class TopicStats:
    """Per-topic counts of what a reader decoded and what it skipped as bad."""

    decoded: int = 0
    skipped: int = 0
    last_error: str = ''


@dataclass
class ReaderStats:
    topics: dict = field(default_factory=dict)

    def of(self, topic):
        return self.topics.setdefault(topic, TopicStats())

    @property
    def skipped(self):
        return sum(s.skipped for s in self.topics.values())


class BagReader:
    """
    Read a ROS 2 bag as core types: ``with BagReader(path) as bag: for m in bag.messages()``.

    ``on_error='raise'`` (default) raises DatasetError at the first bad message, naming bag,
    topic, message index and field; ``'skip'`` skips it, counts it in ``stats`` and logs it.
    Header stamps must not go backwards within a topic (TF topics excepted) by more than
    REORDER_TOLERANCE_NS: a recording keeps arrival order, and a transport may reorder a little.
    """

    def __init__(self, path, on_error='raise'):
        if on_error not in ('raise', 'skip'):
            raise ValueError(f'on_error must be raise or skip, got {on_error!r}')
        self.path = Path(path)
        self.on_error = on_error
        self.stats = ReaderStats()
        self._reader = None

    def __enter__(self):
        if not self.path.exists():
            raise DatasetError(f'{self.path}: bag not found')
        try:
            self._reader = Reader(self.path)
            self._reader.open()
        except (ReaderError, OSError, ValueError, KeyError) as err:
            self._reader = self._cut_short(err)
            if self._reader is None:
                raise DatasetError(f'{self.path}: not a readable ROS 2 bag ({err})') from err
        except Exception as err:  # rosbags lets struct/sqlite errors through on broken files
            self._reader = None
            raise DatasetError(f'{self.path}: not a readable ROS 2 bag '
                               f'({type(err).__name__}: {err})') from err
        return self

    def _cut_short(self, err):
        """Open a single .mcap file cut short, for its complete messages (one warning)."""
        if self.path.suffix != '.mcap' or not self.path.is_file():
            return None
        reader = TruncatedMcap(self.path)
        try:
            reader.open()
        except (OSError, ValueError):
            return None
        if not reader.connections:
            return None
        if (self.path.resolve(), reader.size) in _CUT_SHORT_WARNED:
            return reader  # a run opens its bag several times: one warning is enough
        _CUT_SHORT_WARNED.add((self.path.resolve(), reader.size))
        where = (f'the record at byte {reader.stopped_at} of {reader.size} is incomplete'
                 if reader.stopped_at is not None else 'no summary')
        LOG.warning('%s: cut short (%s; rosbags: %s): reading the %d complete messages '
                    'before the cut', self.path, where, err,
                    sum(c.msgcount for c in reader.connections))
        return reader

    def __exit__(self, *exc):
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    @property
    def topics(self):
        """Map each topic to (message type, message count)."""
        self._check_open()
        return {c.topic: (c.msgtype, c.msgcount) for c in self._reader.connections}

    @property
    def start_time_ns(self):
        self._check_open()
        return self._reader.start_time

    @property
    def duration_ns(self):
        self._check_open()
        return self._reader.duration

    def message_count(self, topics=None):
        return sum(count for topic, (_, count) in self.topics.items()
                   if topics is None or topic in topics)

    def _check_open(self):
        if self._reader is None:
            raise DatasetError(f'{self.path}: reader used outside its with-block')

    def _connections(self, topics):
        available = self.topics
        missing = [t for t in topics if t not in available]
        if missing:
            raise DatasetError(f'{self.path}: no topic {", ".join(missing)} in bag (it has: '
                               f'{", ".join(sorted(available)) or "nothing"})')
        return [c for c in self._reader.connections if c.topic in topics]

    def messages(self, topics=None):
        """
        Yield BagMessage for each message of a supported type, in bag time order.

        ``topics``: the topics to read (all by default; ``[]`` reads none). A named topic
        missing from the bag is an error; messages of types without a decoder are passed over.
        """
        self._check_open()
        # None: every topic; an empty list: none (not every topic, as it once was)
        connections = (self._reader.connections if topics is None
                       else self._connections(topics))
        connections = [c for c in connections if c.msgtype in DECODERS]
        if not connections:
            return  # rosbags reads every topic when given none
        store = jazzy_typestore()
        index, last_stamp = {}, {}
        try:
            raw_messages = self._reader.messages(connections=connections)
            for connection, log_t_ns, raw in raw_messages:
                topic = connection.topic
                index[topic] = index.get(topic, -1) + 1
                value = self._decode(store, connection, raw, index[topic], log_t_ns, last_stamp)
                if value is not None:
                    yield BagMessage(topic, connection.msgtype, log_t_ns, value)
        except (ReaderError, OSError) as err:
            raise DatasetError(f'{self.path}: bag is damaged or truncated ({err})') from err

    def raw_messages(self, topics=None):
        """
        Yield (topic, msgtype, log_t_ns, CDR bytes) in bag time order, undecoded.

        For a replay that republishes each message as recorded; ``topics`` as in messages().
        """
        self._check_open()
        # None: every topic; an empty list: none (not every topic, as it once was)
        connections = (self._reader.connections if topics is None
                       else self._connections(topics))
        if not connections:
            return  # rosbags reads every topic when given none
        try:
            for connection, log_t_ns, raw in self._reader.messages(connections=connections):
                yield connection.topic, connection.msgtype, log_t_ns, bytes(raw)
        except (ReaderError, OSError) as err:
            raise DatasetError(f'{self.path}: bag is damaged or truncated ({err})') from err

    def deserialize(self, raw, msgtype):
        """Return the rosbags message of one raw_messages() item (Jazzy type store)."""
        return jazzy_typestore().deserialize_cdr(raw, msgtype)

    def _decode(self, store, connection, raw, number, log_t_ns, last_stamp):
        topic = connection.topic
        where = f'{self.path}: topic {topic} message #{number} (t={log_t_ns} ns)'
        try:
            msg = store.deserialize_cdr(raw, connection.msgtype)
        except Exception as err:  # a truncated or corrupt CDR buffer fails in many ways
            return self._bad(topic, f'{where}: cannot deserialise {connection.msgtype} '
                                    f'({type(err).__name__}: {err})', err)
        try:
            value = DECODERS[connection.msgtype](msg)
        except (DatasetError, ValueError) as err:
            return self._bad(topic, f'{where}: {err}', err)
        t_ns = getattr(value, 't_ns', None)
        if t_ns is not None:
            previous = last_stamp.get(topic)
            # a message that arrived a little late is a reorder (the ingest path sorts it);
            # a stamp far behind the topic's newest is a broken one
            if previous is not None and t_ns < previous - REORDER_TOLERANCE_NS:
                return self._bad(topic, f'{where}: header stamp {t_ns} ns goes backwards '
                                        f'(newest before it {previous} ns)', None)
            last_stamp[topic] = max(t_ns, previous or t_ns)
        self.stats.of(topic).decoded += 1
        return value

    def _bad(self, topic, message, cause):
        if self.on_error == 'raise':
            raise DatasetError(message) from cause
        stats = self.stats.of(topic)
        stats.skipped += 1
        stats.last_error = message
        LOG.warning('skipped: %s', message)
        return None


class BagWriter:
    """
    Write a ROS 2 bag atomically: ``with BagWriter(path) as bag: bag.write(topic, t_ns, msg)``.

    ``path`` ending in ``.mcap`` or ``.db3`` gives a single storage file; any other path a
    rosbag2 directory in ``storage`` ('mcap' or 'sqlite3'). An existing output is refused
    unless ``overwrite``; on an exception nothing is left behind.
    """

    def __init__(self, path, storage='mcap', overwrite=False):
        self.path = Path(path)
        self.single_file = self.path.suffix in _SINGLE_FILE_SUFFIXES
        storage = _SINGLE_FILE_SUFFIXES.get(self.path.suffix, storage)
        if storage not in STORAGES:
            raise DatasetError(f'{self.path}: unknown bag storage {storage!r} (mcap, sqlite3)')
        self.storage = storage
        self.overwrite = overwrite
        self.encoder = MessageEncoder.for_typestore(jazzy_typestore())
        self._output = None
        self._writer = None
        self._connections = {}
        self.counts = {}

    def __enter__(self):
        if self.path.exists() and not self.overwrite:
            raise DatasetError(f'{self.path}: exists already (use --overwrite to replace it)')
        self._output = atomic_output(self.path)
        self._tmp = self._output.__enter__()
        # A single-file bag is written as a rosbag2 directory, then its storage file kept.
        self._bag_dir = self._tmp.parent / 'bag' if self.single_file else self._tmp
        try:
            self._writer = Writer(self._bag_dir, version=Writer.VERSION_LATEST,
                                  storage_plugin=STORAGES[self.storage])
            self._writer.open()
        except (WriterError, OSError) as err:
            self._output.__exit__(type(err), err, err.__traceback__)
            raise DatasetError(f'{self.path}: cannot create bag ({err})') from err
        return self

    def __exit__(self, exc_type, exc, tb):
        try:
            self._writer.close()
            if exc_type is None and self.single_file:
                (storage_file,) = self._bag_dir.glob(f'*{self.path.suffix}')
                shutil.move(storage_file, self._tmp)
        except BaseException as err:
            self._output.__exit__(type(err), err, err.__traceback__)
            raise
        # With an exception pending, atomic_output discards the partial bag.
        self._output.__exit__(exc_type, exc, tb)
        return False

    def add_topic(self, topic, msgtype, latched=False):
        """
        Declare a topic (write does it implicitly); latched topics offer TRANSIENT_LOCAL.

        ``/tf_static`` is always latched, as every tf2 static broadcaster publishes it.
        """
        if topic in self._connections:
            connection = self._connections[topic]
            if connection.msgtype != msgtype:
                raise DatasetError(f'{self.path}: topic {topic} is {connection.msgtype}, '
                                   f'cannot also write {msgtype}')
            return connection
        qos = [LATCHED_QOS] if latched or topic.endswith('tf_static') else []
        connection = self._writer.add_connection(topic, msgtype, typestore=jazzy_typestore(),
                                                 offered_qos_profiles=qos)
        self._connections[topic] = connection
        self.counts[topic] = 0
        return connection

    def write(self, topic, t_ns, msg):
        """Serialise and write one message (a rosbags message object) at bag time t_ns."""
        connection = self.add_topic(topic, msg.__msgtype__)
        raw = jazzy_typestore().serialize_cdr(msg, msg.__msgtype__)
        self._writer.write(connection, int(t_ns), raw)
        self.counts[topic] += 1


def write_from(src, dst, skip_s, overwrite=False):
    """
    Write the bag ``src`` from ``skip_s`` seconds in to ``dst``: a start while driving.

    Latched topics (``/tf_static``, camera_info) are kept from before the cut, stamped at it,
    so the shorter bag still describes its sensors. Returns ``dst``.
    """
    with BagReader(src) as reader, BagWriter(dst, overwrite=overwrite) as writer:
        cut = reader.start_time_ns + int(skip_s * 1e9)
        for topic, msgtype, t_ns, raw in reader.raw_messages():
            latched = topic.endswith(('tf_static', 'camera_info'))
            if t_ns >= cut or latched:
                writer.write(topic, max(t_ns, cut), reader.deserialize(raw, msgtype))
    return dst
