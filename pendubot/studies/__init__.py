"""Studies on top of the public co-simulation API (:func:`cosim.scenario.load_scenario`, :func:`cosim.master.run`):
the chapter-6 reproduction, parameter sweeps on Dask, robustness, region of attraction."""
