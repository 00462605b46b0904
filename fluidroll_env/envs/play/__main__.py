"""``python -m fluidroll_env.play``: drive a FluidRoll robot with the keyboard."""

import sys

from fluidroll_env.envs.play import main

sys.exit(main())
