"""Package data: the bundled vehicles files (found with importlib.resources, see interface/resources.py)."""
