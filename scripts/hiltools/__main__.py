"""python -m hiltools (what scripts/hil runs)."""

import sys

from hiltools.cli import main

sys.exit(main())
