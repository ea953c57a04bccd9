"""Package data: the bundled controllers files (found with importlib.resources, see interface/resources.py)."""
