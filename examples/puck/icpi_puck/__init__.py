"""icpi-puck: an icpi task plugin. `icpi_puck.puck` is the MuJoCo task `puck-gc`."""
