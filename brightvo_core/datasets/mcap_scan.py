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
A linear reader for an MCAP file cut short (a recorder killed mid-write).

rosbags reads an MCAP through its summary at the end, which a killed recorder never writes.
The records before the cut are still whole: this reads them front to back (the format is a
magic, then ``opcode u8, length u64, content`` records; messages sit in chunks, compressed
with zstd or lz4 or not at all) and stops at the first record that does not fit or parse.
It offers the part of rosbags' Reader interface that BagReader uses, messages in log time
order as rosbags gives them (the file is memory-mapped, the messages sorted as views into it).
"""

from dataclasses import dataclass
import mmap
import struct

MAGIC = b'\x89MCAP0\r\n'
_SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _DATA_END, _FOOTER = 0x03, 0x04, 0x05, 0x06, 0x0F, 0x02


@dataclass
class Connection:
    """What BagReader needs of a rosbags Connection."""

    channel_id: int
    topic: str
    msgtype: str
    msgcount: int = 0


class TruncatedMcap:
    """The complete messages of an MCAP file, read front to back; see the module docstring."""

    def __init__(self, path):
        self.path = path
        self.stopped_at = None  # byte offset of the first incomplete record (None: none)
        self.size = 0
        self._connections = {}
        self._schemas = {}
        self.start_time = 0
        self.duration = 0

    def open(self):  # noqa: A003 - rosbags' Reader interface
        data = self._map()
        self.size = len(data)
        if bytes(data[:len(MAGIC)]) != MAGIC:
            raise ValueError('no MCAP magic at the start')
        stamps = [t for _, t, _ in self._scan(data)]
        if stamps:
            self.start_time, self.duration = min(stamps), max(stamps) - min(stamps) + 1

    def close(self):
        pass

    @property
    def connections(self):
        return list(self._connections.values())

    def messages(self, connections=()):
        """Yield (Connection, log time, CDR bytes) of the connections, in log time order."""
        wanted = {c.channel_id for c in connections}
        # views into the mapped file (no copy of a plain chunk); sorted, then copied one by one
        found = [m for m in self._scan(self._map(), count=False) if m[0].channel_id in wanted]
        found.sort(key=lambda m: m[1])  # stable: file order among equal stamps
        for channel, log_t_ns, view in found:
            yield channel, log_t_ns, bytes(view)

    def _map(self):
        """Return the file memory-mapped: a cut recording may be larger than memory."""
        with open(self.path, 'rb') as stream:
            return memoryview(mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ))

    def _scan(self, data, count=True):
        """Yield (Connection, log time, CDR bytes); sets ``stopped_at`` where it had to stop."""
        offset = len(MAGIC)
        while offset < len(data):
            record = _record(data, offset)
            if record is None:
                self.stopped_at = offset
                # the chunk being written when the recorder died: its whole records count
                yield from self._partial_chunk(data, offset, count)
                return
            opcode, content, offset = record
            if opcode in (_DATA_END, _FOOTER):
                return  # a whole file: the summary after this is not needed
            try:
                if opcode == _CHUNK:
                    for inner_op, inner in _chunk_records(content):
                        yield from self._take(inner_op, inner, count)
                else:
                    yield from self._take(opcode, content, count)
            except (struct.error, ValueError, UnicodeDecodeError):
                self.stopped_at = offset - len(content) - 9
                return

    def _partial_chunk(self, data, offset, count):
        if offset + 9 > len(data) or data[offset] != _CHUNK:
            return
        try:
            for opcode, inner in _chunk_records(memoryview(data)[offset + 9:], partial=True):
                yield from self._take(opcode, inner, count)
        except (struct.error, ValueError, UnicodeDecodeError):
            return

    def _take(self, opcode, content, count):
        if opcode == _SCHEMA:
            schema_id, = struct.unpack_from('<H', content)
            self._schemas[schema_id], _ = _string(content, 2)
        elif opcode == _CHANNEL:
            channel_id, schema_id = struct.unpack_from('<HH', content)
            topic, _ = _string(content, 4)
            if channel_id not in self._connections:
                self._connections[channel_id] = Connection(
                    channel_id, topic, self._schemas.get(schema_id, ''))
        elif opcode == _MESSAGE:
            channel_id, _, log_t_ns, _ = struct.unpack_from('<HIQQ', content)
            channel = self._connections.get(channel_id)
            if channel is not None:
                channel.msgcount += count
                yield channel, log_t_ns, content[22:]


def _record(data, offset):
    """Return (opcode, content, next offset), or None when the record runs past the end."""
    if offset + 9 > len(data):
        return None
    opcode, length = struct.unpack_from('<BQ', data, offset)
    end = offset + 9 + length
    if end > len(data):
        return None
    return opcode, memoryview(data)[offset + 9:end], end


def _string(content, offset):
    length, = struct.unpack_from('<I', content, offset)
    end = offset + 4 + length
    if end > len(content):
        raise ValueError('string past the end of its record')
    return bytes(content[offset + 4:end]).decode(), end


def _chunk_records(content, partial=False):
    """Yield the records inside a chunk, decompressed (``partial``: a cut, plain chunk)."""
    _, _, uncompressed_size, _ = struct.unpack_from('<QQQI', content)
    compression, offset = _string(content, 28)
    length, = struct.unpack_from('<Q', content, offset)
    payload = content[offset + 8:offset + 8 + length]  # a view: plain chunks are not copied
    if partial and compression:
        return  # a cut compressed stream does not decompress
    if compression == 'zstd':
        import zstandard
        payload = zstandard.ZstdDecompressor().decompress(bytes(payload), uncompressed_size)
    elif compression == 'lz4':
        import lz4.frame
        payload = lz4.frame.decompress(bytes(payload))
    elif compression:
        raise ValueError(f'unknown chunk compression {compression!r}')
    position = 0
    while position < len(payload):
        record = _record(payload, position)
        if record is None:
            if partial:
                return
            raise ValueError('a record runs past its chunk')
        opcode, inner, position = record
        yield opcode, inner
