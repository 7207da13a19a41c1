"""Co-simulation master: scenarios, the tick loop (FMUs or in-process blocks) and results."""

#: How the blocks of a scenario run (:func:`cosim.runtime.open_runtime`): ``fmu``, each block's FMU
#: through fmpy; ``inprocess``, the plain Python blocks. Here, so that the command line's choices
#: cost no import of the runtimes.
MODES = ("fmu", "inprocess")
