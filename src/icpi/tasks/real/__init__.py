"""Real systems and what they see: `task` (`RealTask`, the template of every task whose rollouts
run on hardware), `roll_real` (the `roll-gc-real` task, one instance of it), the executors that
run a policy on the user's robot (`executor`: the protocol, any state dimension; `executor_sim`,
an executor that simulates `roll-gc-real`), the guard and interrupt handling around an executor
call (`guard`, `interrupts`), and the camera model and ball tracker (`camera`, `tracker`) that
turn frames into pixel states -- shared with the simulated twin `roll-gc`, whose state goes
through the same camera-and-pixels path. See docs/real-systems.md.
"""
