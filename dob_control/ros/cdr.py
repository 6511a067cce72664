"""
The hot path's messages in CDR, by hand: PoseStamped and TwistStamped to and from bytes.

rclpy converts a Python message to C and serializes it on every publish, and back on every
take (`rclpy.serialization.serialize_message`: about 17 us for a PoseStamped here, plus the
generated setters' checks on each field assigned before it); these two layouts are fixed, so
`struct` does the same in about 1-2 us. A publisher takes the bytes as they are
(``Publisher.publish(bytes)``: rclpy's public serialized path) and a take returns them
(``take_message(type, raw=True)``). `test/unit/test_cdr.py` checks both directions against
rclpy's own serialization, for frame ids of every alignment.

Layout (ROS 2's CDR, little endian, XCDR1; alignment counted from the end of the 4-byte
encapsulation header): ``int32 sec, uint32 nanosec, uint32 length, frame_id + NUL``, padding
to 8, then the doubles (PoseStamped: position x, y, z, orientation x, y, z, w; TwistStamped:
linear x, y, z, angular x, y, z).
"""
from __future__ import annotations

import struct

ENCAPSULATION = b'\x00\x01\x00\x00'
"""CDR, little endian, no options."""
_HEAD = struct.Struct('<iII')
_POSE = struct.Struct('<7d')
_TWIST = struct.Struct('<6d')


def _frame_end(n_chars: int) -> int:
    """Payload offset of the doubles after a frame id of `n_chars` characters."""
    end = 12 + n_chars + 1
    return (end + 7) & ~7


class StampedLayout:
    """One stamped message layout with a fixed frame id (its bytes are reused per message)."""

    def __init__(self, frame_id: str, body: struct.Struct):
        frame = frame_id.encode()
        self._body = body
        self._off = 4 + _frame_end(len(frame))
        self._buf = bytearray(self._off + body.size)
        self._buf[:4] = ENCAPSULATION
        _HEAD.pack_into(self._buf, 4, 0, 0, len(frame) + 1)
        self._buf[16:16 + len(frame)] = frame

    def encode(self, stamp_ns: int, values) -> bytes:
        """Return the message stamped `stamp_ns` (ns) with the doubles `values`."""
        buf = self._buf
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        struct.pack_into('<iI', buf, 4, sec, nanosec)
        self._body.pack_into(buf, self._off, *values)
        return bytes(buf)


def decode(data: bytes, body: struct.Struct) -> tuple[str, int, tuple]:
    """
    Return ``(frame_id, stamp_ns, doubles)`` of a stamped message of layout `body`.

    Raises ValueError for bytes that are not such a message (short, a big-endian or unknown
    encapsulation, a frame id that runs past the end or is not NUL-terminated).
    """
    if len(data) < 16 or data[:4] != ENCAPSULATION:
        raise ValueError(f'not a little-endian CDR message ({len(data)} bytes)')
    sec, nanosec, n = _HEAD.unpack_from(data, 4)
    end = 16 + n
    if n < 1 or end > len(data) or data[end - 1] != 0:
        raise ValueError(f'frame_id of {n} bytes does not fit a {len(data)}-byte message')
    off = 4 + _frame_end(n - 1)
    if off + body.size > len(data):
        raise ValueError(f'{len(data)} bytes: too short for the message')
    frame = data[16:end - 1].decode('utf-8', 'replace')
    return frame, sec * 1_000_000_000 + nanosec, body.unpack_from(data, off)


POSE = _POSE
TWIST = _TWIST
