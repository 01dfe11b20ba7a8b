"""``python -m t3kr_pin.cli``: the ``t3kr`` command."""

import sys

from t3kr_pin.cli import main

sys.exit(main())
