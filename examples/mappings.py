"""The two single-integrator-to-unicycle mappings the examples compare, chosen by name."""

from __future__ import annotations

from typing import Any

from nidmpc.robotarium import create_pmpc_si_to_uni_mapping, create_si_to_uni_mapping

MAPPINGS = ("fixed", "pmpc")


def make_mapping(mapping: str) -> tuple[Any, Any]:
    """``(si_to_uni_dyn, uni_to_si_states)`` for ``"fixed"`` (l = 0.05 m) or ``"pmpc"``."""
    if mapping == "fixed":
        return create_si_to_uni_mapping(projection_distance=0.05)
    if mapping == "pmpc":
        return create_pmpc_si_to_uni_mapping()
    raise ValueError(f"mapping = {mapping!r}: expected 'fixed' or 'pmpc'")
