"""``python -m nidmpc``: the ``nidmpc`` command."""

from __future__ import annotations

import sys

from nidmpc.cli import main

if __name__ == "__main__":
    sys.exit(main())
