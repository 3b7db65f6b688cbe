"""Development tools of the symquad repository (not shipped in the wheel): ``python -m dev.mutation``."""
