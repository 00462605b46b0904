"""``python -m fluidroll_env.benchmark``: the multi-seed benchmark's command line."""

import sys

from fluidroll_env.studies.benchmark.cli import main

if __name__ == "__main__":
    sys.exit(main())
