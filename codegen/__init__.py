"""symquad's C generator: symbolic law -> optimised expression graph -> C printer -> templates."""
