"""``python -m skillmotion``: the ``skillmotion`` command."""

import sys

from skillmotion.cli import main

sys.exit(main())
