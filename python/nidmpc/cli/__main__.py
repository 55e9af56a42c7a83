"""``python -m nidmpc.cli``: the ``nidmpc`` command."""

import sys

from nidmpc.cli import main

sys.exit(main())
