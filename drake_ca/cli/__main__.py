"""``python -m drake_ca.cli``: the ``drake-ca`` command."""

import sys

from drake_ca.cli.main import main

sys.exit(main())
