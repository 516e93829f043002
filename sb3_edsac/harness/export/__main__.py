"""``python -m sb3_edsac.harness.export``: the same as ``sb3-edsac export`` (:func:`sb3_edsac.harness.export.cli.main`)."""

import sys

from sb3_edsac.harness.export.cli import main

raise SystemExit(main(sys.argv[1:]))
