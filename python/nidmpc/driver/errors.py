"""Exceptions raised by the board driver, the tracker client and the emulator launcher."""

from __future__ import annotations

__all__ = [
    "DriverError",
    "EmulatorError",
    "LinkClosed",
    "LinkTimeout",
    "ProtocolError",
    "StillDriving",
    "TrackerError",
    "UnsupportedIface",
]


class DriverError(RuntimeError):
    """Base class of every error the driver raises about a link or a board."""


class ProtocolError(DriverError):
    """A reply arrived but is malformed or does not match the request that was sent."""


class UnsupportedIface(ProtocolError):
    """The board answered but did not recognise an iface (its status array is short).

    This is how a real, unextended board answers the ``wheels`` and ``encoders`` extensions.
    """


class LinkTimeout(DriverError):
    """No complete reply (or tracker frame) arrived within the timeout."""


class LinkClosed(DriverError):
    """The port is gone or unusable (device removed, pty closed, port could not be opened)."""


class StillDriving(DriverError):
    """The board acknowledged the stop, but the wheel speeds it reports back still turn."""


class TrackerError(DriverError):
    """The tracker feed failed: connection lost or a frame that is not what the feed promises."""


class EmulatorError(DriverError):
    """The emulator process could not be started or misbehaved."""
