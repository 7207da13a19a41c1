"""The pendubot application: the command line, the docs generator and the studies, above the
block core (:mod:`pendubot_fmu`) and the co-simulation kernel and masters (:mod:`cosim`)."""
