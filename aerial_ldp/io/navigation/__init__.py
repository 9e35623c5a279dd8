"""The navigation of a flight (being split by source: see records.py)."""

from aerial_ldp.io.navigation.records import *  # noqa: F401,F403
from aerial_ldp.io.navigation.records import __all__  # noqa: F401
