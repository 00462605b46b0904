"""``python -m fluidroll_env.export``: the command line of the policy exports."""

import sys

from fluidroll_env.deploy.export.cli import main

sys.exit(main())
