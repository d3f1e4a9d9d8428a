"""Declared layouts: flat arrays described once, as named fields in order.

A `Layout` is the one description of a packed array (the parameter row of the
compiled kernels, the observation vector, the reward columns): field names,
sizes, units and meaning. Offsets, slices, bounds and documentation tables are
derived from it, so that no module keeps integer indices by hand. Sizes may be
symbols (``"N"``, the rotor count) that `Layout.sized` replaces by numbers.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class Field:
    """One named block of a layout: ``size`` entries (an int, or a symbol such as
    ``"N"`` or ``"3N"`` resolved by `Layout.sized`), its unit and what it means."""

    name: str
    size: int | str
    unit: str = ""
    meaning: str = ""

    def resolved(self, sizes: Mapping[str, int]) -> Field:
        if isinstance(self.size, int):
            return self
        symbol = self.size.lstrip("0123456789")
        factor = int(self.size[: len(self.size) - len(symbol)] or 1)
        if symbol not in sizes:
            raise KeyError(f"field {self.name!r} has size {self.size!r}: give {symbol}=")
        return replace(self, size=factor * int(sizes[symbol]))


class Layout:
    """Fields in order; with every size known, each has an offset and a slice."""

    def __init__(self, fields: Iterable[Field]) -> None:
        self.fields = tuple(fields)
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate field names in layout: {names}")
        self._by_name = {f.name: f for f in self.fields}
        self._start: dict[str, int] = {}
        offset = 0
        self.size: int | None = None
        for f in self.fields:
            self._start[f.name] = offset
            if not isinstance(f.size, int):
                break  # offsets after a symbolic size are known only once sized
            offset += f.size
        else:
            self.size = offset

    def sized(self, **sizes: int) -> Layout:
        """This layout with symbolic sizes replaced (``N=4``); fields of size 0 are dropped."""
        fields = [f.resolved(sizes) for f in self.fields]
        return Layout(f for f in fields if f.size)

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def __iter__(self):
        return iter(self.fields)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fields)

    def field(self, name: str) -> Field:
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"no field {name!r} in layout; fields: {list(self.names)}") from None

    def start(self, name: str) -> int:
        """Offset of the field ``name`` (known if every field before it has a numeric size)."""
        self.field(name)
        if name not in self._start:
            raise KeyError(f"offset of {name!r} depends on a symbolic size: use Layout.sized(...)")
        return self._start[name]

    def slice(self, name: str) -> slice:
        size = self.field(name).size
        if not isinstance(size, int):
            raise KeyError(f"size of {name!r} is symbolic ({size!r}): use Layout.sized(...)")
        start = self.start(name)
        return slice(start, start + size)

    def offsets(self, names: Iterable[str]) -> np.ndarray:
        """Offsets of ``names`` as an int64 array (-1 for a field this layout lacks):
        how compiled kernels receive positions they must not hard-code."""
        return np.array([self._start[n] if n in self._by_name else -1 for n in names], dtype=np.int64)

    def fill(self, values: Mapping[str, float | np.ndarray]) -> np.ndarray:
        """A float64 vector of this layout with each field set from ``values`` (a
        scalar broadcast over the field, or an array of its size); every field is required."""
        missing = [n for n in self.names if n not in values]
        if missing or self.size is None:
            raise KeyError(f"fill needs a value for every field; missing {missing}")
        out = np.empty(self.size)
        for f in self.fields:
            out[self.slice(f.name)] = values[f.name]
        return out

    def markdown(self, columns: tuple[str, ...] = ("field", "size", "unit", "meaning"), offsets: bool = True) -> str:
        """A Markdown table of the fields, with each one's offset (an expression such
        as ``35 + 2N`` after symbolic sizes) unless ``offsets`` is False."""
        header = ["offset", *columns] if offsets else list(columns)
        lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
        number, symbols = 0, {}  # the offset so far: number + sum of count * symbol
        for f in self.fields:
            terms = [str(number)] if number or not symbols else []
            terms += [f"{c if c > 1 else ''}{sym}" for sym, c in symbols.items()]
            cells = {"field": f"`{f.name}`", "size": str(f.size), "unit": f.unit, "meaning": f.meaning}
            row = ([" + ".join(terms)] if offsets else []) + [cells[c].replace("|", "\\|") for c in columns]
            lines.append("| " + " | ".join(row) + " |")
            if isinstance(f.size, int):
                number += f.size
            else:
                symbol = f.size.lstrip("0123456789")
                symbols[symbol] = symbols.get(symbol, 0) + int(f.size[: len(f.size) - len(symbol)] or 1)
        return "\n".join(lines)
