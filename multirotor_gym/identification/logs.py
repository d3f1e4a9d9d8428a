"""Flight logs: the CSV schema a user's own log is fitted from, and its checks.

CSV schema (one header row, comma-separated, SI units, body axes FRD):

| column | meaning | unit |
|---|---|---|
| ``time`` | sample time, strictly increasing | s |
| ``ax``, ``ay``, ``az`` | accelerometer specific force (a - g in body axes; ~(0, 0, -9.81) at hover) | m/s^2 |
| ``p``, ``q``, ``r`` | gyro body rates | rad/s |
| ``u``, ``v``, ``w`` | body-axis airspeed (air-relative CG velocity) | m/s |
| ``omega_1`` ... ``omega_N`` | rotor speeds, rotor order of the vehicle's ``rotor_positions`` | rad/s |

Optional columns: ``roll``, ``pitch``, ``yaw`` [rad], ``voltage_1..N`` [V], ``current_1..N`` [A];
other columns are ignored. Every error is one line naming the column (and row) at fault.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

BASE_COLUMNS = ("time", "ax", "ay", "az", "p", "q", "r", "u", "v", "w")


def required_columns(n_rotors: int) -> tuple[str, ...]:
    return BASE_COLUMNS + tuple(f"omega_{i + 1}" for i in range(n_rotors))


def validate_log(log: dict[str, np.ndarray], n_rotors: int, source: str = "log") -> dict[str, np.ndarray]:
    """Check a column -> array mapping against the schema; returns float arrays.

    Raises ValueError for: missing columns (all named), unequal lengths, fewer than 3 rows,
    NaN or inf (column and first row), time not strictly increasing (first row), negative
    rotor speeds."""
    missing = [c for c in required_columns(n_rotors) if c not in log]
    if missing:
        raise ValueError(f"{source}: missing column(s) {missing} (schema: {list(required_columns(n_rotors))})")
    out: dict[str, np.ndarray] = {}
    length = None
    for name, values in log.items():
        try:
            arr = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{source}: column {name!r} is not numeric") from None
        if arr.ndim != 1:
            raise ValueError(f"{source}: column {name!r} must be 1-D, got shape {arr.shape}")
        if length is None:
            length = arr.size
        elif arr.size != length:
            raise ValueError(f"{source}: column {name!r} has {arr.size} rows, expected {length}")
        out[name] = arr
    if length is None or length < 3:
        raise ValueError(f"{source}: needs at least 3 rows, got {length or 0}")
    for name in required_columns(n_rotors):
        bad = np.flatnonzero(~np.isfinite(out[name]))
        if bad.size:
            raise ValueError(f"{source}: column {name!r} has NaN or inf at row {int(bad[0])} (must be finite)")
    dt = np.diff(out["time"])
    if np.any(dt <= 0):
        k = int(np.flatnonzero(dt <= 0)[0])
        raise ValueError(
            f"{source}: column 'time' must be strictly increasing; row {k + 1} ({out['time'][k + 1]}) "
            f"<= row {k} ({out['time'][k]})"
        )
    for i in range(n_rotors):
        name = f"omega_{i + 1}"
        if np.any(out[name] < 0):
            raise ValueError(f"{source}: column {name!r} must be >= 0 rad/s (rotor speed)")
    return out


def read_csv(path: str | Path, n_rotors: int) -> dict[str, np.ndarray]:
    """Read and check a CSV log in the schema above."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"log file not found: {path}")
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise ValueError(f"{path}: empty file (no header row)") from None
        rows = list(reader)
    if len(set(header)) != len(header):
        raise ValueError(f"{path}: duplicate column names in the header")
    cols: dict[str, list[float]] = {h: [] for h in header}
    for k, row in enumerate(rows, start=2):
        if not row:
            continue
        if len(row) != len(header):
            raise ValueError(f"{path}: line {k} has {len(row)} fields, the header has {len(header)}")
        for h, cell in zip(header, row):
            try:
                cols[h].append(float(cell))
            except ValueError:
                raise ValueError(f"{path}: line {k}, column {h!r}: {cell!r} is not a number") from None
    return validate_log({h: np.array(v) for h, v in cols.items()}, n_rotors, source=str(path))


def write_csv(path: str | Path, log: dict[str, np.ndarray]) -> Path:
    """Write a column -> array mapping as a CSV log (columns in the mapping's order)."""
    path = Path(path)
    names = list(log)
    data = np.column_stack([np.asarray(log[n], dtype=np.float64) for n in names])
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        w.writerows([[repr(float(x)) for x in row] for row in data])
    return path


__all__ = ["BASE_COLUMNS", "read_csv", "required_columns", "validate_log", "write_csv"]
