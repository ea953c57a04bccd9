"""The situational controller (pure Python and numpy; never imports Exudyn or plant/)."""
from .settings import Settings, load_settings
from .situational import Controller

__all__ = ["Controller", "Settings", "load_settings"]
