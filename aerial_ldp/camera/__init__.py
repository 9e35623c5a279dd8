"""Camera models, pose and the attitude conventions (being split by concept: see model.py)."""

from aerial_ldp.camera.model import *  # noqa: F401,F403
from aerial_ldp.camera.model import __all__  # noqa: F401
