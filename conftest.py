"""Run-wide settings: notebooks executed by the test run take their short path."""

import os

os.environ.setdefault("T3KR_QUICK", "1")
