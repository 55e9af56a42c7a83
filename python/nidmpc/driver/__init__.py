"""Serial driver for GRITSbot X-family boards, the tracker client and the emulator launcher.

The driver needs only pyserial; it does not import the solver (``nidmpc._core``).
"""

from __future__ import annotations

from nidmpc.driver.board import (
    GRITSBOT,
    GRITSBOT_X,
    GTERNAL,
    PROFILES,
    Board,
    PendingReply,
    PortProvider,
    Profile,
    Transaction,
)
from nidmpc.driver.emulator import Emulator, find_emulator
from nidmpc.driver.errors import (
    DriverError,
    EmulatorError,
    LinkClosed,
    LinkTimeout,
    ProtocolError,
    StillDriving,
    TrackerError,
    UnsupportedIface,
)
from nidmpc.driver.protocol import Entry, Framer
from nidmpc.driver.tracker import Frame, Tracker

__all__ = [
    "GRITSBOT",
    "GRITSBOT_X",
    "GTERNAL",
    "PROFILES",
    "Board",
    "DriverError",
    "Emulator",
    "EmulatorError",
    "Entry",
    "Frame",
    "Framer",
    "LinkClosed",
    "LinkTimeout",
    "PendingReply",
    "PortProvider",
    "Profile",
    "ProtocolError",
    "StillDriving",
    "Tracker",
    "TrackerError",
    "Transaction",
    "UnsupportedIface",
    "find_emulator",
]
