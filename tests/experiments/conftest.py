"""Makes ``sweep_cells`` (the tests' cheap cell functions) importable here and in the sweep's worker
processes, which start with this process's ``sys.path``."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
