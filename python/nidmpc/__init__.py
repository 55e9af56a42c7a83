"""nidmpc: parametric MPC for the near-identity diffeomorphism of differential-drive robots."""

from __future__ import annotations

from nidmpc._core import __version__

__all__ = ["__version__"]
