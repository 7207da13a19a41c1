"""The application on top of the block core and the co-simulation kernel: commands and studies."""
