"""``python -m lorm.cli``: the ``lorm`` command."""

import sys

from lorm.cli import main

sys.exit(main())
