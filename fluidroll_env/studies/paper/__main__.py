"""``python -m fluidroll_env.studies.paper``: the study's command line."""

import sys

from fluidroll_env.studies.paper.cli import main

sys.exit(main())
