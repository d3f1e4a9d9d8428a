"""A minimal ULog writer for tests (pyulog only reads ULog files).

Follows the ULog file format of PX4 (docs.px4.io, "ULog File Format"), little endian:

* header, 16 bytes: the magic ``ULog`` 0x01 0x12 0x35, version 1, uint64 start timestamp [us];
* definitions: a flag-bits message ('B': 8 compat + 8 incompat flag bytes, all 0, and 3 uint64
  appended offsets, 0), one format message ('F': ``name:type field;type field;...``) per
  message and nested type, and parameters ('P': uint8 key length, key ``"type name"``, value);
* data: one add-logged-message ('A': uint8 multi_id, uint16 msg_id, name) per topic and its
  data messages ('D': uint16 msg_id, then the fields packed in format order), merged by
  timestamp with each topic's own sample order kept (a non-monotonic topic stays so).

Every message starts with a 3-byte header: uint16 payload size, uint8 type.
"""

from __future__ import annotations

import heapq
import struct
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

MAGIC = b"ULog\x01\x12\x35"
VERSION = 1
_CODES = {
    "int8_t": "b",
    "uint8_t": "B",
    "int16_t": "h",
    "uint16_t": "H",
    "int32_t": "i",
    "uint32_t": "I",
    "int64_t": "q",
    "uint64_t": "Q",
    "float": "f",
    "double": "d",
    "bool": "?",
}
_INTS = {"b", "B", "h", "H", "i", "I", "q", "Q", "?"}

#: A subset of PX4's uORB messages, fields named as in PX4's msg files (only those tests need,
#: plus an unused neighbour or two so that field offsets are not all zero).
PX4_FORMATS: dict[str, list[tuple[str, str]]] = {
    "sensor_combined": [
        ("uint64_t", "timestamp"),
        ("float[3]", "gyro_rad"),
        ("uint32_t", "gyro_integral_dt"),
        ("int32_t", "accelerometer_timestamp_relative"),
        ("float[3]", "accelerometer_m_s2"),
        ("uint32_t", "accelerometer_integral_dt"),
    ],
    "vehicle_angular_velocity": [("uint64_t", "timestamp"), ("uint64_t", "timestamp_sample"), ("float[3]", "xyz")],
    "vehicle_acceleration": [("uint64_t", "timestamp"), ("uint64_t", "timestamp_sample"), ("float[3]", "xyz")],
    "vehicle_attitude": [("uint64_t", "timestamp"), ("uint64_t", "timestamp_sample"), ("float[4]", "q")],
    "vehicle_local_position": [
        ("uint64_t", "timestamp"),
        ("uint64_t", "timestamp_sample"),
        ("float", "x"),
        ("float", "y"),
        ("float", "z"),
        ("float", "vx"),
        ("float", "vy"),
        ("float", "vz"),
    ],
    "wind": [
        ("uint64_t", "timestamp"),
        ("uint64_t", "timestamp_sample"),
        ("float", "windspeed_north"),
        ("float", "windspeed_east"),
    ],
    "esc_report": [
        ("uint64_t", "timestamp"),
        ("uint32_t", "esc_errorcount"),
        ("int32_t", "esc_rpm"),
        ("float", "esc_voltage"),
        ("float", "esc_current"),
        ("uint8_t", "actuator_function"),
    ],
    "esc_status": [("uint64_t", "timestamp"), ("uint8_t", "esc_count"), ("esc_report[8]", "esc")],
    "battery_status": [("uint64_t", "timestamp"), ("float", "voltage_v"), ("float", "current_a")],
}


def _message(kind: str, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), ord(kind)) + payload


def _split(type_str: str) -> tuple[str, int]:
    """'float[3]' -> ('float', 3); 'float' -> ('float', 0)."""
    if "[" in type_str:
        base, size = type_str[:-1].split("[")
        return base, int(size)
    return type_str, 0


def flatten(name: str, formats: Mapping[str, Sequence[tuple[str, str]]], prefix: str = "") -> list[tuple[str, str]]:
    """(field name as pyulog names it, struct code) of every primitive field of message ``name``, in order."""
    out: list[tuple[str, str]] = []
    for type_str, field in formats[name]:
        base, size = _split(type_str)
        names = [f"{prefix}{field}[{i}]" for i in range(size)] if size else [f"{prefix}{field}"]
        for n in names:
            if base in _CODES:
                out.append((n, _CODES[base]))
            else:
                out.extend(flatten(base, formats, prefix=n + "."))
    return out


def _parameter(name: str, value) -> bytes:
    kind, code = ("int32_t", "<i") if isinstance(value, (int, np.integer)) else ("float", "<f")
    key = f"{kind} {name}".encode()
    return _message("P", struct.pack("<B", len(key)) + key + struct.pack(code, value))


def write_ulog(
    path: str | Path,
    topics: Mapping[str, Mapping[str, Sequence]],
    *,
    formats: Mapping[str, Sequence[tuple[str, str]]] = PX4_FORMATS,
    params: Mapping[str, float] | None = None,
    start_us: int = 0,
) -> Path:
    """Write ``topics`` (name -> {flattened field -> one value per sample}, with "timestamp" [us])
    as a ULog file; fields a topic does not give are written as 0."""
    path = Path(path)
    blobs = [MAGIC + struct.pack("<BQ", VERSION, start_us)]
    blobs.append(_message("B", bytes(16) + struct.pack("<3Q", 0, 0, 0)))
    for name, fields in formats.items():
        blobs.append(_message("F", f"{name}:{''.join(f'{t} {f};' for t, f in fields)}".encode()))
    for key, value in (params or {}).items():
        blobs.append(_parameter(key, value))
    streams = []
    for msg_id, (name, data) in enumerate(topics.items()):
        blobs.append(_message("A", struct.pack("<BH", 0, msg_id) + name.encode()))
        layout = flatten(name, formats)
        unknown = set(data) - {n for n, _ in layout}
        if unknown:
            raise KeyError(f"{name}: no field(s) {sorted(unknown)} in its format")
        fmt = "<H" + "".join(code for _, code in layout)
        count = len(data["timestamp"])
        cols = [data.get(n, np.zeros(count)) for n, _ in layout]

        def messages(msg_id=msg_id, fmt=fmt, cols=cols, layout=layout, count=count):
            for k in range(count):
                row = [int(c[k]) if code in _INTS else float(c[k]) for c, (_, code) in zip(cols, layout)]
                yield int(row[[n for n, _ in layout].index("timestamp")]), _message("D", struct.pack(fmt, msg_id, *row))

        streams.append(messages())
    blobs.extend(blob for _, blob in heapq.merge(*streams, key=lambda item: item[0]))
    path.write_bytes(b"".join(blobs))
    return path
