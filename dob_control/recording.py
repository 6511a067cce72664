"""
MCAP recordings that standard ROS 2 tools read, written and read without a graph.

The recordings of docs/reference.md §6.

Writing (`Recorder`):

- ROS 2 profile, ``cdr`` message encoding, ``ros2msg`` schemas holding the *full* concatenated
  definition (the message's ``.msg`` text, then each nested type after a line of 80 ``=`` and
  ``MSG: pkg/Type``, the rosbag2 layout), so rosbag2, Foxglove and mcap-ros2-support decode
  every message without having the message packages installed.
- Messages are serialised with ``rclpy.serialization.serialize_message`` (the same CDR the
  middleware puts on the wire), not by a hand-written encoder.
- Chunked and compressed (zstd if ``zstandard`` is importable, else lz4, else none).
- Crash-safe: the file is written through an *unbuffered* stream, and a chunk is closed and
  written out when it reaches ``chunk_size`` bytes or is ``flush_interval_s`` old (wall time).
  A process killed with SIGKILL therefore leaves a file whose every completed chunk (with the
  schemas and channels it needs, which precede it) is on disk; only the open chunk is lost.
  Such a file has no summary section; read it sequentially (`read_messages` does; with the
  ``mcap`` package, ``mcap.reader.NonSeekingReader`` or ``StreamReader``, stopping at
  ``mcap.exceptions.EndOfFile``).
- `Recorder.close` (also on ``with`` exit, and what the nodes call on Ctrl-C) writes the last
  chunk, the summary and the footer: a finalised file that seeking readers index directly.
- The experiment's settings go in an MCAP *metadata* record (by convention named
  ``experiment``); string keys, values JSON-encoded unless already strings.

Reading (`read_messages`, `read_metadata`, `read_experiment`) yields typed rclpy message
objects (deserialised with ``rclpy.serialization``) from finalised and truncated files alike.
Only ``rclpy.serialization`` and message classes are used: no context, node or graph.
"""
from __future__ import annotations

import importlib
import io
import json
import os
import random
import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator

from mcap.exceptions import EndOfFile, McapError
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, MCAP0_MAGIC, Writer

ROS2_PROFILE = Profile.ROS2
SCHEMA_ENCODING = SchemaEncoding.ROS2
MESSAGE_ENCODING = MessageEncoding.CDR
EXPERIMENT_METADATA = 'experiment'
LIBRARY = 'dob_control.recording'
_TRUNCATED = (EndOfFile, struct.error)
"""What the mcap stream reader raises where a file ends inside a record (a killed recorder):
EndOfFile, or struct.error when the cut falls inside a record's fixed-size fields."""

_PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
               'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}
_IDL_TO_MSG = {'boolean': 'bool', 'octet': 'byte', 'float': 'float32', 'double': 'float64',
               'long double': 'float64', 'char': 'char', 'wchar': 'char', 'int8': 'int8',
               'uint8': 'uint8', 'int16': 'int16', 'uint16': 'uint16', 'int32': 'int32',
               'uint32': 'uint32', 'int64': 'int64', 'uint64': 'uint64', 'string': 'string',
               'wstring': 'wstring'}


def best_compression() -> CompressionType:
    """Pick zstd when ``zstandard`` is installed, else lz4 when ``lz4`` is, else none."""
    try:
        import zstandard  # noqa: F401
        return CompressionType.ZSTD
    except ImportError:
        pass
    try:
        import lz4.frame  # noqa: F401
        return CompressionType.LZ4
    except ImportError:
        return CompressionType.NONE


# ---------------------------------------------------------------------------------------------
# message types and their definitions
# ---------------------------------------------------------------------------------------------

def type_name(msg_or_class) -> str:
    """``'geometry_msgs/msg/PoseStamped'`` for a message instance or class."""
    cls = msg_or_class if isinstance(msg_or_class, type) else type(msg_or_class)
    pkg = cls.__module__.split('.')[0]
    return f'{pkg}/msg/{cls.__name__}'


def message_class(name: str):
    """Return the Python class of ``'pkg/msg/Type'`` (``'pkg/Type'`` accepted)."""
    parts = name.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3:
        raise ValueError(f'not a ROS message type name: {name!r}')
    module = importlib.import_module(f'{parts[0]}.{parts[1]}')
    return getattr(module, parts[2])


def _short(name: str) -> str:
    parts = name.split('/')
    return f'{parts[0]}/{parts[-1]}'


def _msg_file_text(pkg: str, name: str) -> str | None:
    try:
        from ament_index_python.packages import get_package_share_directory
        path = Path(get_package_share_directory(pkg)) / 'msg' / f'{name}.msg'
    except Exception:  # noqa: BLE001 - package not in the ament index
        return None
    return path.read_text() if path.is_file() else None


def _text_from_class(cls) -> str:
    """Regenerate a ``.msg`` text from the class's field types (fallback, no comments)."""
    lines = []
    for field, idl in cls.get_fields_and_field_types().items():
        suffix = ''
        if idl.startswith('sequence<'):
            inner = idl[len('sequence<'):-1]
            if ',' in inner:
                inner, bound = (x.strip() for x in inner.split(','))
                suffix = f'[<={bound}]'
            else:
                suffix = '[]'
            idl = inner
        elif idl.endswith(']'):
            idl, size = idl[:-1].split('[')
            suffix = f'[{size}]'
        bound = ''
        for s in ('string<', 'wstring<'):
            if idl.startswith(s):
                bound = '<=' + idl[len(s):-1]
                idl = s[:-1]
        base = _IDL_TO_MSG.get(idl, idl)
        lines.append(f'{base}{bound}{suffix} {field}')
    return '\n'.join(lines) + '\n'


def _field_types(text: str, pkg: str) -> list[str]:
    """Non-primitive field types referenced by a ``.msg`` text, as ``pkg/Type``."""
    found = []
    for raw in text.splitlines():
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) < 2 or '=' in parts[1] or '=' in line.split(None, 1)[1].split()[0]:
            continue
        ftype = parts[0].split('[', 1)[0].split('<=', 1)[0]
        if ftype in _PRIMITIVES:
            continue
        if ftype == 'Header':
            ftype = 'std_msgs/Header'
        elif '/' not in ftype:
            ftype = f'{pkg}/{ftype}'
        found.append(_short(ftype))
    return found


def _definition_text(name: str) -> str:
    pkg, _, tname = _short(name).partition('/')
    text = _msg_file_text(pkg, tname)
    if text is None:
        text = _text_from_class(message_class(name))
    return text


def message_definition(msg_or_class_or_name) -> str:
    """Return the full ``ros2msg`` definition: the type's text, then every nested type once."""
    name = (msg_or_class_or_name if isinstance(msg_or_class_or_name, str)
            else type_name(msg_or_class_or_name))
    main = _definition_text(name)
    seen = {_short(name)}
    order = []
    queue = _field_types(main, _short(name).split('/')[0])
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        order.append(dep)
        text = _definition_text(dep)
        queue.extend(_field_types(text, dep.split('/')[0]))
    out = main.rstrip('\n') + '\n'
    for dep in order:
        out += '=' * 80 + f'\nMSG: {dep}\n' + _definition_text(dep).rstrip('\n') + '\n'
    return out


# ---------------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------------

class _UnbufferedFile:
    """
    What the mcap writer needs of a stream (write/tell/flush/close), unbuffered.

    Every write goes straight to the kernel, so a killed process loses nothing it has written.
    """

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0
        self.bytes_written = 0

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        self._pos += len(data)
        self.bytes_written = self._pos
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def fsync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def _metadata_values(values: dict) -> dict[str, str]:
    return {str(k): v if isinstance(v, str) else json.dumps(v) for k, v in values.items()}


class Recorder:
    """
    Write ROS messages to an MCAP file (see the module docstring).

    Parameters
    ----------
    path : str or Path
        Output file; its directory is created.
    chunk_size : int
        Uncompressed bytes after which a chunk is closed and written (default 256 KiB).
    flush_interval_s : float
        A chunk is also closed when it is this old (wall clock), which bounds what a crash can
        lose; ``0`` disables.
    compression : CompressionType or str or None
        ``'zstd'``, ``'lz4'``, ``'none'``; default: the best installed.
    metadata : dict, optional
        Written at once as the ``experiment`` metadata record.

    """

    def __init__(self, path, *, chunk_size: int = 256 * 1024, flush_interval_s: float = 1.0,
                 compression=None, metadata: dict | None = None):
        from rclpy.serialization import serialize_message
        self._serialize = serialize_message
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if compression is None:
            compression = best_compression()
        elif isinstance(compression, str):
            compression = CompressionType[compression.upper()]
        self.compression = compression
        self._stream = _UnbufferedFile(self.path)
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=compression)
        self._writer.start(profile=ROS2_PROFILE, library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self._flush_interval = float(flush_interval_s)
        self._last_flush = time.monotonic()
        self._pending = 0
        self.message_count = 0
        self.messages_on_disk = 0
        """Messages in chunks already written to the file (what a crash now would keep)."""
        self.closed = False
        if metadata:
            self.add_metadata(EXPERIMENT_METADATA, metadata)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def channel(self, topic: str, msg_type) -> int:
        """Register ``topic`` with its type (class, instance or ``'pkg/msg/Type'``)."""
        name = msg_type if isinstance(msg_type, str) else type_name(msg_type)
        known = self._channels.get(topic)
        if known:
            if known[1] != name:
                raise ValueError(f'topic {topic} is recorded as {known[1]}, not {name}')
            return known[0]
        schema_id = self._schemas.get(name)
        if schema_id is None:
            schema_id = self._writer.register_schema(
                name, SCHEMA_ENCODING, message_definition(name).encode())
            self._schemas[name] = schema_id
        cid = self._writer.register_channel(topic, MESSAGE_ENCODING, schema_id)
        self._channels[topic] = (cid, name)
        return cid

    def write(self, topic: str, msg, log_time_ns: int | None = None,
              publish_time_ns: int | None = None) -> None:
        """Serialise and append ``msg`` on ``topic`` at ``log_time_ns`` (default: now)."""
        self.write_serialized(topic, type(msg), self._serialize(msg), log_time_ns,
                              publish_time_ns)

    def write_serialized(self, topic: str, msg_type, data: bytes, log_time_ns=None,
                         publish_time_ns=None) -> None:
        """Append already CDR-serialised bytes (e.g. from a raw subscription)."""
        if self.closed:
            raise RuntimeError(f'recording {self.path} is closed')
        known = self._channels.get(topic)
        cid = known[0] if known else self.channel(topic, msg_type)
        if log_time_ns is None:
            log_time_ns = time.time_ns()
        before = self._stream.bytes_written
        self._writer.add_message(channel_id=cid, log_time=int(log_time_ns), data=data,
                                 publish_time=int(log_time_ns if publish_time_ns is None
                                                  else publish_time_ns),
                                 sequence=self.message_count & 0xFFFFFFFF)
        self.message_count += 1
        if self._stream.bytes_written != before:  # a chunk was closed and is on disk
            self.messages_on_disk = self.message_count
        self._pending += 1
        if self._flush_interval > 0 and self._pending % 64 == 0:
            now = time.monotonic()
            if now - self._last_flush >= self._flush_interval:
                self.flush()

    def add_metadata(self, name: str, values: dict) -> None:
        """Write a metadata record (non-string values are JSON-encoded)."""
        self._writer.add_metadata(name, _metadata_values(values))

    def flush(self) -> None:
        """Close the open chunk and write it out now."""
        self._writer.flush()
        self.messages_on_disk = self.message_count
        self._pending = 0
        self._last_flush = time.monotonic()

    @property
    def bytes_written(self) -> int:
        return self._stream.bytes_written

    def close(self) -> None:
        """Write the last chunk, the summary and the footer. Idempotent."""
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.finish()
            self._stream.fsync()
        finally:
            self._stream.close()


# ---------------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RecordedMessage:
    topic: str
    log_time_ns: int
    message: Any
    publish_time_ns: int = 0

    def __iter__(self):  # unpack as (topic, log_time_ns, message)
        return iter((self.topic, self.log_time_ns, self.message))


@dataclass
class _ReadState:
    truncated: bool = False


def _decompress(chunk: Chunk) -> bytes:
    # the chunk's compression names ('', 'zstd', 'lz4') are the MCAP specification's; the
    # mcap package writes them as literals too (mcap.writer), it has no constants for them
    if chunk.compression == '':
        data = chunk.data
    elif chunk.compression == 'zstd':
        import zstandard
        data = zstandard.ZstdDecompressor().decompress(
            chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == 'lz4':
        import lz4.frame
        data = lz4.frame.decompress(chunk.data)
    else:
        raise McapError(f'unsupported chunk compression {chunk.compression!r}')
    if len(data) != chunk.uncompressed_size:
        raise McapError('chunk decompressed to the wrong size')
    return data


def _read_inner(cls, data: bytes, start: int, end: int):
    return cls.read(ReadDataStream(io.BytesIO(data[start:end])))


def iter_raw(path, topics: Iterable[str] | None = None,
             state: _ReadState | None = None) -> Iterator[tuple[Channel, Schema, Message]]:
    """
    Every message record of ``path`` in file order as ``(channel, schema, message)``, undecoded.

    A truncated file (no footer, e.g. a killed recorder) yields what its complete chunks hold and
    sets ``state.truncated``.

    Chunks are decompressed whole and walked with ``struct`` (records of unwanted topics are
    skipped without building objects), several times faster than the generic record parser.
    """
    wanted = set(topics) if topics is not None else None
    op_message, op_schema, op_channel = (int(Opcode.MESSAGE), int(Opcode.SCHEMA),
                                         int(Opcode.CHANNEL))
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    wanted_ids: set[int] = set()
    unpack = struct.unpack_from

    def add_channel(ch: Channel):
        channels[ch.id] = ch
        if wanted is None or ch.topic in wanted:
            wanted_ids.add(ch.id)

    with open(path, 'rb') as f:
        reader = StreamReader(f, emit_chunks=True, record_size_limit=None)
        try:
            for rec in reader.records:
                if isinstance(rec, Chunk):
                    try:
                        data = _decompress(rec)
                    except Exception:  # noqa: BLE001 - a torn last chunk
                        if state is not None:
                            state.truncated = True
                        return
                    pos, n = 0, len(data)
                    while pos + 9 <= n:
                        op = data[pos]
                        (length,) = unpack('<Q', data, pos + 1)
                        body, end = pos + 9, pos + 9 + length
                        if op == op_message:
                            cid, seq, lt, pt = unpack('<HIQQ', data, body)
                            if cid in wanted_ids:
                                ch = channels[cid]
                                yield ch, schemas.get(ch.schema_id), Message(
                                    channel_id=cid, sequence=seq, log_time=lt,
                                    publish_time=pt, data=data[body + 22:end])
                        elif op == op_schema:
                            sc = _read_inner(Schema, data, body, end)
                            schemas[sc.id] = sc
                        elif op == op_channel:
                            add_channel(_read_inner(Channel, data, body, end))
                        pos = end
                elif isinstance(rec, Message):
                    if rec.channel_id in wanted_ids:
                        ch = channels[rec.channel_id]
                        yield ch, schemas.get(ch.schema_id), rec
                elif isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    add_channel(rec)
        except _TRUNCATED:  # no footer: the file ends inside (or right after) a record
            if state is not None:
                state.truncated = True


def read_messages(path, topics: Iterable[str] | None = None,
                  state: _ReadState | None = None) -> Iterator[RecordedMessage]:
    """
    Typed messages of ``path`` (optionally only ``topics``), in file order.

    For files this module writes, file order is log time order.
    """
    from rclpy.serialization import deserialize_message
    classes: dict[int, Any] = {}
    for ch, schema, rec in iter_raw(path, topics, state):
        cls = classes.get(ch.id)
        if cls is None:
            if ch.message_encoding != MESSAGE_ENCODING or schema is None:
                raise McapError(f'{path}: channel {ch.topic} is not CDR with a schema')
            cls = classes[ch.id] = message_class(schema.name)
        yield RecordedMessage(ch.topic, rec.log_time, deserialize_message(rec.data, cls),
                              rec.publish_time)


def read_metadata(path) -> dict[str, dict[str, str]]:
    """All metadata records of ``path``, by name (raw string values)."""
    out: dict[str, dict[str, str]] = {}
    with open(path, 'rb') as f:
        try:
            for rec in StreamReader(f, emit_chunks=True, record_size_limit=None).records:
                if isinstance(rec, Metadata):
                    out.setdefault(rec.name, {}).update(rec.metadata)
        except _TRUNCATED:
            pass
    return out


def decode_metadata_values(values: dict[str, str]) -> dict[str, Any]:
    """JSON-decode metadata values where they are JSON, keep the others as strings."""
    out = {}
    for k, v in values.items():
        try:
            out[k] = json.loads(v)
        except (ValueError, TypeError):
            out[k] = v
    return out


def read_experiment(path) -> dict[str, Any]:
    """Return the ``experiment`` metadata of ``path``, values JSON-decoded ({} if absent)."""
    return decode_metadata_values(read_metadata(path).get(EXPERIMENT_METADATA, {}))


def topic_types(path) -> dict[str, str]:
    """``{topic: 'pkg/msg/Type'}`` of the channels in ``path``."""
    schemas: dict[int, str] = {}
    out: dict[str, str] = {}
    with open(path, 'rb') as f:
        try:
            for rec in StreamReader(f, record_size_limit=None).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec.name
                elif isinstance(rec, Channel):
                    out[rec.topic] = schemas.get(rec.schema_id, '')
        except _TRUNCATED:
            pass
    return out


# ---------------------------------------------------------------------------------------------
# fast columns for the stamped 3-vectors the analyses need
# ---------------------------------------------------------------------------------------------

VECTOR_TYPES = {'geometry_msgs/msg/PoseStamped': 'pose.position',
                'geometry_msgs/msg/TwistStamped': 'twist.linear',
                'geometry_msgs/msg/Vector3Stamped': 'vector'}
"""Types whose first field after the header is a 3-vector of float64 (the field named)."""


def _columns_from_cdr(datas: list[bytes]):
    """
    ``(stamps_ns, xyz)`` of same-length little-endian CDR messages, or None.

    The messages are laid out as ``Header`` then three float64, read without building message
    objects; None if the layout does not hold (then the caller decodes message by message).
    """
    import numpy as np
    n_bytes = len(datas[0])
    if any(len(d) != n_bytes for d in datas) or datas[0][1] != 1:  # 1: CDR little endian
        return None
    buf = np.frombuffer(b''.join(datas), np.uint8).reshape(len(datas), n_bytes)
    strlen = buf[:, 12:16].copy().view('<u4').ravel()
    if np.any(strlen != strlen[0]):
        return None
    body = 12 + int(strlen[0])                # data offset (after the 4 encapsulation bytes)
    off = 4 + ((body + 7) // 8) * 8           # float64 aligned to 8 within the data
    if off + 24 > n_bytes:
        return None
    sec = buf[:, 4:8].copy().view('<i4').ravel().astype(np.int64)
    nsec = buf[:, 8:12].copy().view('<u4').ravel().astype(np.int64)
    xyz = buf[:, off:off + 24].copy().view('<f8').reshape(len(datas), 3)
    return sec * 1_000_000_000 + nsec, xyz


def read_stamped_vectors(path, topics: Iterable[str], state: _ReadState | None = None):
    """
    ``{topic: (stamps_ns int64 array, xyz float64 (n, 3) array)}`` for the topics of ``path``.

    For PoseStamped (position), TwistStamped (linear) and Vector3Stamped topics, in file order.

    Reads the CDR bytes directly into numpy columns (the layout is checked; anything
    unexpected falls back to decoding each message with rclpy), which is what makes offline
    analysis of long recordings fast. Topics absent from the file map to empty arrays. A
    truncated file sets ``state.truncated`` (as `iter_raw`).
    """
    import numpy as np
    topics = list(topics)
    raw: dict[str, list[bytes]] = {t: [] for t in topics}
    types: dict[str, str] = {}
    for ch, schema, rec in iter_raw(path, topics, state):
        raw[ch.topic].append(rec.data)
        types[ch.topic] = schema.name if schema is not None else ''
    out = {}
    for topic, datas in raw.items():
        if not datas:
            out[topic] = (np.zeros(0, np.int64), np.zeros((0, 3)))
            continue
        field = VECTOR_TYPES.get(types[topic])
        if field is None:
            raise ValueError(f'{path}: {topic} is {types[topic]}, not a stamped 3-vector type')
        cols = _columns_from_cdr(datas)
        if cols is None:
            from rclpy.serialization import deserialize_message
            cls = message_class(types[topic])
            stamps, xyz = [], []
            for d in datas:
                m = deserialize_message(d, cls)
                v = m
                for part in field.split('.'):
                    v = getattr(v, part)
                stamps.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
                xyz.append((v.x, v.y, v.z))
            cols = np.asarray(stamps, np.int64), np.asarray(xyz, float)
        out[topic] = cols
    return out


# ---------------------------------------------------------------------------------------------
# ending a recording on a stamp, and where recordings may go
# ---------------------------------------------------------------------------------------------

class StampDrain:
    """
    When every recorded stream has delivered its messages up to a run's last stamp.

    A recorder that subscribes to several topics sees each of them in order (one publisher
    per topic, reliable) but not in step with the others: on a busy machine one subscription
    can lag the topic that ended the run by a good part of it. A recording therefore ends
    on the run's last stamp, not on a wall-clock grace: it is complete once every expected
    topic has delivered a message stamped at or after ``end_ns``.

    Parameters
    ----------
    end_ns : int
        The run's last stamp, ns (simulated time in lockstep).
    topics : iterable of str
        Topics expected to reach ``end_ns`` (each published once per measurement step).
    last_seen : dict, optional
        ``{topic: stamp_ns}`` already delivered.

    """

    def __init__(self, end_ns: int, topics, last_seen: dict | None = None):
        self.end_ns = int(end_ns)
        self.topics = tuple(topics)
        self.last: dict[str, int] = {t: (last_seen or {}).get(t, -1) for t in self.topics}

    def note(self, topic: str, stamp_ns: int) -> None:
        """Note that a message on ``topic`` stamped ``stamp_ns`` was delivered."""
        if topic in self.last and stamp_ns > self.last[topic]:
            self.last[topic] = int(stamp_ns)

    def missing(self) -> list[str]:
        """Return the expected topics that have not reached ``end_ns`` yet (empty: complete)."""
        return [t for t in self.topics if self.last[t] < self.end_ns]

    @property
    def complete(self) -> bool:
        return not self.missing()

    def describe_missing(self) -> str:
        """``'/robot/velocity (last 0.560 s)'``-style list of what is missing, for a message."""
        parts = []
        for t in self.missing():
            last = self.last[t]
            parts.append(f'{t} (last {last * 1e-9:.3f} s)' if last >= 0 else f'{t} (nothing)')
        return ', '.join(parts)


_PROBE_ATTEMPTS = 50
"""How often the output-folder probe starts again when another process changed its parents."""


class _Raced(Exception):
    """A parent directory appeared or vanished under the probe (another process probing)."""


def output_dir_problem(path) -> str | None:
    """
    Why ``path`` cannot be (made) a writable directory, or None if it can.

    Checked before any work starts, so that a long computation or an experiment does not end
    on an unwritable output. The answer is the file system's own: the missing directories are
    made, a file is created in the last one, and what was made is removed again. Permission
    bits alone do not tell (root may write everywhere by them, yet ``/proc`` takes no new
    directory and a read-only mount no file).

    Other processes may probe or make the same parents at the same moment (two nodes given
    ``run/a`` and ``run/b``): a parent that appears or vanishes under the probe starts it
    again (up to ``_PROBE_ATTEMPTS`` times), it is never a refusal. A parent that another
    probe made and still used when this one ended may stay behind, empty.
    """
    text = str(path)
    if text.strip() == '':
        return 'an empty path; give a directory'
    p = Path(text)
    for _ in range(_PROBE_ATTEMPTS):
        try:
            return _probe_once(p)
        except _Raced:
            time.sleep(random.uniform(0.0, 0.002))
    return (f'{p} cannot be created: its parent directories kept changing under another '
            'process; choose another path')


def _probe_once(p: Path) -> str | None:
    """One probe of `p` (see `output_dir_problem`); raises `_Raced` when a parent changed."""
    try:
        if p.exists() and not p.is_dir():
            return f'{p} exists and is not a directory; give a directory path'
        probe = p
        while not probe.exists():
            if probe.parent == probe:
                break
            probe = probe.parent
        if not probe.is_dir():
            if not probe.exists() and not os.path.lexists(probe):
                raise _Raced                 # it was there a moment ago
            return f'{probe} is not a directory, so {p} cannot be created; choose another path'
        if not os.access(probe, os.W_OK | os.X_OK):
            if not probe.exists():
                raise _Raced
            return (f'{probe} is not writable, so {p} cannot be created there; choose another '
                    'path')
    except OSError as err:                 # a name too long, a loop of symbolic links
        return f'{p} cannot be created: {err.strerror}; choose another path'
    return _try_directory(p)


def _try_directory(p: Path) -> str | None:
    """Make the missing part of `p`, write a file in it, remove what was made; the failure."""
    import tempfile
    made, step = [], p
    try:
        for step in reversed((p, *p.parents)):
            if step.exists():
                continue
            try:
                os.mkdir(step)
            except FileExistsError:
                if step.is_dir():            # another process made it just now
                    continue
                if not os.path.lexists(step):
                    raise _Raced from None   # ... and removed it again
                raise
            except FileNotFoundError:
                raise _Raced from None       # a parent just checked was removed
            made.append(step)
        step = p
        try:
            with tempfile.TemporaryFile(dir=p):
                pass
        except FileNotFoundError:
            raise _Raced from None           # `p` (made by another probe) was removed
    except OSError as err:
        where = f' (at {step})' if step != p else ''
        what = 'created' if made or step != p or not p.is_dir() else 'written to'
        return f'{p} cannot be {what}: {err.strerror}{where}; choose another path'
    finally:
        for d in reversed(made):
            try:
                os.rmdir(d)
            except OSError:                  # another probe's folder is in it: it stays
                pass
    return None


MCAP_MAGIC = MCAP0_MAGIC
"""The 8 bytes every MCAP file starts with."""


def mcap_problem(path) -> str | None:
    """Why ``path`` is not an MCAP recording one can read (one line), or None."""
    p = Path(path)
    if not p.exists():
        return f'{p}: no such file'
    if not p.is_file():
        return f'{p}: not a regular file'
    try:
        with open(p, 'rb') as f:
            head = f.read(len(MCAP_MAGIC))
    except OSError as err:
        return f'{p}: cannot read ({err.strerror})'
    if head != MCAP_MAGIC:
        return f'{p}: not an MCAP file (it does not start with the MCAP magic bytes)'
    return None
