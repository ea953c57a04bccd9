"""The situational controller (pure Python and numpy; never imports Exudyn or plant/)."""
from .settings import Settings, load_settings
from .situational import Controller, PeriodError

__all__ = ["Controller", "PeriodError", "Settings", "load_settings"]
