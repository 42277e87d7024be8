"""icpi-throw: an icpi task plugin. `icpi_throw.throw` is the pure-Python task `throw-gc`;
`icpi_throw.real` the same task on your robot, `throw-gc-real` (a `RealTask`), with
`icpi_throw.executor_sim`, an executor that simulates it."""
