"""Controllers: the inner loop and the outer loops, with their designs."""

from .inner import InnerLoop
from .outer import LQROuter, NLCOuter, PDOuter

__all__ = ["InnerLoop", "PDOuter", "NLCOuter", "LQROuter"]
