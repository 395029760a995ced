"""``python -m sunkit.cli``: the ``sunkit`` command."""

import sys

from sunkit.cli import main

sys.exit(main())
