"""Real systems and what they see: `roll_real` (the `roll-gc-real` task), the executors that run
a policy on the user's robot (`executor`, and `executor_sim`, an executor that simulates), and
the camera model and ball tracker (`camera`, `tracker`) that turn frames into pixel states --
shared with the simulated twin `roll-gc`, whose state goes through the same camera-and-pixels
path. See docs/real-systems.md.
"""
