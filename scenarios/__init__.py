"""Package data: the bundled scenarios files (found with importlib.resources, see interface/resources.py)."""
