"""Package data: the bundled sweeps files (found with importlib.resources, see interface/resources.py)."""
