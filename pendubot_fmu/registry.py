"""Registry of the block types: scenario ``fmu = "<type>"`` names one of these."""
from __future__ import annotations

from .blocks import Block
from .channel import Channel
from .controllers import InnerLoop, LQROuter, NLCOuter, PDOuter
from .controllers.constrained import ConstrainedMPC
from .controllers.excitation import Excitation
from .controllers.fullstate import FullStateLQR
from .controllers.mpc import MPC1, MPC2, NonlinearMPC
from .controllers.swingup import IOFLSwingUp, SimpleSwingUp, Supervisor
from .filters import ButterworthFilter
from .plant import Plant
from .signals import SignalSource

BLOCKS: dict[str, type[Block]] = {
    cls.type_name: cls
    for cls in (Plant, ButterworthFilter, InnerLoop, PDOuter, NLCOuter, LQROuter, MPC1, MPC2, NonlinearMPC, ConstrainedMPC,
                FullStateLQR, IOFLSwingUp, SimpleSwingUp, Supervisor, SignalSource, Channel, Excitation)
}


def block_class(type_name: str) -> type[Block]:
    """The block class registered as ``type_name``.

    Raises
    ------
    KeyError
        With the list of known types, if ``type_name`` is unknown.
    """
    try:
        return BLOCKS[type_name]
    except KeyError:
        raise KeyError(f"unknown FMU '{type_name}' (known: {', '.join(sorted(BLOCKS))})") from None
