"""Development tools of the symquad repository (not shipped in the wheel): ``python -m dev.mutation``
(mutation testing) and ``python -m dev.report`` (the documentation's measured figures)."""
