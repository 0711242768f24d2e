"""``python -m jaxcalli.cli``: the ``jaxcalli`` command."""

import sys

from . import main

sys.exit(main())
