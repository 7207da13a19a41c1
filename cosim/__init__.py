"""Co-simulation master: scenarios, the tick loop (FMUs or in-process blocks) and results."""
