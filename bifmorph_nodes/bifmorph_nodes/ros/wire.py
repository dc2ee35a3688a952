"""The loop's two messages as the CDR bytes rclpy sends, packed and unpacked with ``struct``.

``sensor/sample`` and ``actuator/command`` go back and forth once per
control period, and rclpy's conversion between a Python message and its C
form costs more than the plant's whole step: on a sample, 6 us to publish
a message object instead of its bytes and 9 us to build one from bytes,
hot; several times that on the cold cores of the lockstep loop. The plant
and the controller therefore publish and take these two topics serialized
(``Publisher.publish(bytes)``, ``create_subscription(..., raw=True)``).
The bytes on the wire are the ones rclpy would send (tests check
both directions against ``rclpy.serialization``), so every other node,
the recorder and a rig driver see ordinary typed messages.

Both messages are a ``std_msgs/Header`` followed by fixed-size fields, so
one :class:`HeaderedFormat` describes each: the header's length depends
only on its ``frame_id``, and the body's layout is fixed once it starts at
its first field's alignment.
"""
from __future__ import annotations

import struct
from collections import namedtuple

from bifmorph_msgs.msg import ActuatorCommand, SensorSample

#: CDR little-endian encapsulation, the four bytes before every message.
ENCAPSULATION = b"\x00\x01\x00\x00"
#: ``struct`` code and CDR alignment of each primitive field type.
#: (names as ``get_fields_and_field_types`` gives them)
PRIMITIVES = {"boolean": ("?", 1), "octet": ("B", 1), "char": ("B", 1),
              "int8": ("b", 1), "uint8": ("B", 1), "int16": ("h", 2), "uint16": ("H", 2),
              "int32": ("i", 4), "uint32": ("I", 4), "int64": ("q", 8), "uint64": ("Q", 8),
              "float": ("f", 4), "double": ("d", 8)}
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: sec, nanosec
_LENGTH = struct.Struct("<I")  # a string's length, its terminating NUL included
_FRAME_ID_AT = len(ENCAPSULATION) + _STAMP.size  # where the frame_id's length lies


class HeaderedFormat:
    """CDR layout of a message type made of a ``std_msgs/Header`` and fixed-size fields.

    Parameters
    ----------
    msg_type : type
        A rosidl-generated message class whose first field is ``header``
        (``std_msgs/Header``) and whose other fields are primitives.

    Attributes
    ----------
    Body : type
        Named tuple of the fields after the header, in message order.
    """

    def __init__(self, msg_type):
        fields = list(msg_type.get_fields_and_field_types().items())
        if not fields or fields[0] != ("header", "std_msgs/Header"):
            raise TypeError(f"{msg_type.__name__} does not start with a std_msgs/Header")
        codes, offset, self._alignment = "<", 0, None
        for name, kind in fields[1:]:
            if kind not in PRIMITIVES:
                raise TypeError(f"{msg_type.__name__}.{name} is {kind}, not a fixed-size "
                                "primitive")
            code, alignment = PRIMITIVES[kind]
            if self._alignment is None:
                self._alignment = alignment
            elif alignment > self._alignment:  # the layout would depend on the header's length
                raise TypeError(f"{msg_type.__name__}.{name} needs more alignment than the "
                                "body's first field")
            padding = -offset % alignment
            codes += "x" * padding + code
            offset += padding + struct.calcsize("<" + code)
        self.msg_type = msg_type
        self.Body = namedtuple(f"{msg_type.__name__}Body", [name for name, _ in fields[1:]])
        self._body = struct.Struct(codes)
        self._frame_ids: dict[str, bytes] = {}

    def header(self, sec: int, nanosec: int, frame_id: str = "") -> bytes:
        """Encapsulation, header and the padding before the body, for this stamp and frame."""
        tail = self._frame_ids.get(frame_id)
        if tail is None:
            text = frame_id.encode() + b"\x00"
            end = _FRAME_ID_AT + _LENGTH.size + len(text)
            padding = -(end - len(ENCAPSULATION)) % self._alignment
            tail = self._frame_ids[frame_id] = _LENGTH.pack(len(text)) + text + b"\x00" * padding
        return ENCAPSULATION + _STAMP.pack(sec, nanosec) + tail

    def encode(self, header: bytes, *body) -> bytes:
        """The serialized message: ``header`` (:meth:`header`, :meth:`decode`), then ``body``."""
        return header + self._body.pack(*body)

    def decode(self, data: bytes) -> tuple[bytes, tuple]:
        """``(header, body)`` of a serialized message: the header's bytes as :meth:`header`
        gives them (reusable to answer with the same stamp and frame) and the :attr:`Body`.

        Raises
        ------
        struct.error
            For bytes that are not a little-endian CDR message of this type
            (another encapsulation, or too short).
        """
        if data[:2] != ENCAPSULATION[:2]:
            raise struct.error(f"not little-endian CDR: encapsulation {data[:2].hex() or 'none'}")
        (length,) = _LENGTH.unpack_from(data, _FRAME_ID_AT)
        end = _FRAME_ID_AT + _LENGTH.size + length
        start = end + -(end - len(ENCAPSULATION)) % self._alignment
        return data[:start], self.Body._make(self._body.unpack_from(data, start))

    @staticmethod
    def stamp_seconds(header: bytes) -> float:
        """The stamp of a header from :meth:`header` or :meth:`decode`, in seconds."""
        sec, nanosec = _STAMP.unpack_from(header, len(ENCAPSULATION))
        return sec + nanosec * 1e-9


SAMPLE = HeaderedFormat(SensorSample)
COMMAND = HeaderedFormat(ActuatorCommand)
