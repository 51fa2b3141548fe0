"""Tools: the ``lar-sim`` command line and what it runs (headless runs, bring-up, report,
validate, bench, soak). The top layer: nothing below imports it."""
