"""``python -m sb3_edsac <command> ...``: the ``sb3-edsac`` console script (see :mod:`sb3_edsac.harness.cli`)."""

import sys

from sb3_edsac.harness.cli import main

if __name__ == "__main__":
    sys.exit(main())
