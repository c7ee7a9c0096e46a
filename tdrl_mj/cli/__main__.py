"""`python -m tdrl_mj.cli ...`: the same as the `tdrl-mj` script."""

import sys

from tdrl_mj.cli import main

sys.exit(main())
