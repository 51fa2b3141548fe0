"""``python -m lar_sim`` is ``lar-sim``."""

import sys

from lar_sim.tools.cli import main

sys.exit(main())
