"""``python -m fluidroll_env.hil``: the command line of the hardware-in-the-loop harness."""

import sys

from fluidroll_env.deploy.hil.cli import main

sys.exit(main())
