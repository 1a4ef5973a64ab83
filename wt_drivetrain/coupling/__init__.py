from .contract import *  # noqa: F401,F403
