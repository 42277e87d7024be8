"""The robot arms of the simulated tasks, generated from their published kinematics.

`panda` (Franka Emika Panda, modified DH parameters; the slide and roll tasks) and `ur5e`
(Universal Robots UR5e, standard DH parameters; the rope-swing tasks) each write the MJCF of
their arm with the tool its task holds, and give the kinematics the tasks plan with. The MJCF
files beside them (``panda.xml``, ``panda_block.xml``, ``ur5e.xml``) are package data that the
task scenes attach; `generate` writes them (``python -m icpi.tasks.arms.generate``) and a test
regenerates them and compares bytes.
"""
