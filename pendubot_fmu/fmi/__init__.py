"""FMI shell: the generic pythonfmu adapter and the FMU builder."""
