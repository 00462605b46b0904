"""``python -m fluidroll_env.studies.terrain``: the terrain figures' command line."""

import sys

from fluidroll_env.studies.terrain import main

sys.exit(main())
