"""``python -m bench``: the benchmark suite (bench/suite.py)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the benches import each other

from suite import main

raise SystemExit(main())
