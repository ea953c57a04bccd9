"""The vehicle as an Exudyn multibody model behind a step interface (docs/design.md)."""
from .plant import Plant, PlantError

__all__ = ["Plant", "PlantError"]
