"""Plants the sampled control loop closes through: the library's own model integrated between
samples (:class:`ModelPlant`), and other physics engines behind the same :class:`Plant`
interface."""

from .base import Plant
from .model_plant import INTEGRATORS, ModelPlant

__all__ = ["INTEGRATORS", "ModelPlant", "Plant"]
