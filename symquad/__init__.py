"""symquad: quadrotor models and attitude laws from a thesis, checked and emitted as AVR C."""

__version__ = "0.1.0"
