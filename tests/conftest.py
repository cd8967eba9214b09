"""Every test under tests/ may import the shared test modules of tests/support (e2e_ref, fake_rig)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "support"))
