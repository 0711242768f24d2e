"""``python -m jaxcalli``: the ``jaxcalli`` command (the same as ``python -m jaxcalli.cli``)."""

import sys

from .cli import main

sys.exit(main())
