"""``python -m fluidroll_env.identify``: the command line of system identification."""

import sys

from fluidroll_env.studies.identify.cli import main

sys.exit(main())
