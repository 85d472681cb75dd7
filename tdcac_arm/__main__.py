"""``python -m tdcac_arm``: the same command line as ``tdcac-arm``."""

import sys

from .cli import main

sys.exit(main())
