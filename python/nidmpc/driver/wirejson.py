"""Bounded JSON decoding for what arrives from outside: board replies and tracker frames.

``json.loads`` alone raises ``RecursionError`` on deep nesting and builds integers of any size,
and its duplicate-key rule (the last occurrence wins) differs from the board's. :func:`loads`
decodes with limits instead and raises only ``ValueError`` (``UnicodeDecodeError`` is one), so a
caller that maps ``ValueError`` to its own error type sees every bad input as that type:

- nesting deeper than ``max_depth`` objects and arrays together is rejected before decoding;
- an integer literal with more than ``max_int_digits`` digits is rejected;
- a key that occurs twice in one object keeps its **first** value, as on the board
  (docs/protocol.md section 3).
"""

from __future__ import annotations

import json
import re
from typing import Any

__all__ = ["MAX_INT_DIGITS", "loads", "nesting_depth_exceeds"]

#: Digits of the largest integer literal accepted by default: every signed 64-bit integer fits.
MAX_INT_DIGITS = 19

# A JSON string (escapes included); brackets inside strings do not nest. Linear: each
# alternative consumes at least one byte and the two cannot both match at one position.
_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.DOTALL)
_OPENERS = frozenset(b"[{")
_NOT_BRACKETS = bytes(b for b in range(256) if b not in b"[]{}")


def nesting_depth_exceeds(data: bytes, limit: int) -> bool:
    """True if ``data`` nests objects and arrays (together) deeper than ``limit``.

    Brackets inside strings do not count. Linear in ``len(data)``; a message with at most
    ``limit`` opening brackets in all is accepted without scanning.
    """
    if data.count(b"[") + data.count(b"{") <= limit:
        return False
    depth = 0
    for byte in _STRING.sub(b"", data).translate(None, _NOT_BRACKETS):
        if byte in _OPENERS:
            depth += 1
            if depth > limit:
                return True
        else:
            depth -= 1
    return False


def _first_wins(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    result: dict[str, Any] = {}
    for key, value in pairs:
        result.setdefault(key, value)
    return result


def loads(
    data: bytes,
    *,
    encoding: str,
    max_depth: int,
    max_int_digits: int = MAX_INT_DIGITS,
) -> Any:
    """Decode ``data`` (``encoding`` text holding one JSON value) within the limits above.

    Raises ValueError, with a message naming the rule that was broken, for anything that is not
    one JSON value within the limits. ``NaN`` and ``Infinity`` are decoded as floats; callers
    check finiteness where it matters.
    """
    if nesting_depth_exceeds(data, max_depth):
        raise ValueError(f"nested deeper than {max_depth} levels")
    text = data.decode(encoding)

    def parse_int(literal: str) -> int:
        digits = len(literal) - literal.startswith("-")
        if digits > max_int_digits:
            raise ValueError(
                f"integer {literal[:24]}... has {digits} digits, more than {max_int_digits}"
            )
        return int(literal)

    try:
        return json.loads(text, parse_int=parse_int, object_pairs_hook=_first_wins)
    except RecursionError:  # not reachable within max_depth; kept so only ValueError escapes
        raise ValueError(f"nested deeper than the interpreter allows (limit {max_depth})") from None
