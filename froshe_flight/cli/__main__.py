"""`python -m froshe_flight.cli`: the `froshe` console script."""
import sys

from froshe_flight.cli import main

sys.exit(main())
