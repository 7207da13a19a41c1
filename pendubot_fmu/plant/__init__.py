"""Pendubot plant: dynamics, friction with stiction, actuator and sensors."""

from .plant import Plant

__all__ = ["Plant"]
