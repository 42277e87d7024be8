"""icpi-throw: an icpi task plugin. `icpi_throw.throw` is the pure-Python task `throw-gc`."""
