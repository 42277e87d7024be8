<!-- The scene of `puck-gc` (icpi_puck/puck.py): a striker on a two-axis gantry pushes a puck
     across a table. View it with `python -m mujoco.viewer --mjcf=puck.xml`. Per instance the
     task edits through mujoco.MjSpec the puck-table friction (pair "puck_table") and the puck's
     mass (geom "puck"). -->
<mujoco model="puck">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" gravity="0 0 -9.81"/>
  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.62 0.52 0.42" rgb2="0.55 0.45 0.35"
             width="512" height="512"/>
    <material name="table" texture="grid" texrepeat="40 40"/>
  </asset>
  <worldbody>
    <light pos="0.3 0 2" dir="0 0 -1" castshadow="false"/>
    <camera name="overview" pos="0.3 -0.6 0.45" xyaxes="1 0 0 0 0.6 0.8" fovy="50"/>
    <geom name="table" type="plane" size="2 2 0.01" contype="0" conaffinity="0"
          material="table"/>
    <!-- the gantry's carriage: table-plane x, y (m), servoed by two position actuators; round,
         so that it pushes along the line of the two centres -->
    <body name="striker" pos="0 0 0.02">
      <joint name="striker_x" type="slide" axis="1 0 0"/>
      <joint name="striker_y" type="slide" axis="0 1 0"/>
      <geom name="striker" type="cylinder" size="0.02 0.015" mass="0.5" contype="0"
            conaffinity="0" rgba="0.2 0.3 0.8 1"/>
    </body>
    <!-- the puck's frame is the table-plane origin; it slides, spins and may lift -->
    <body name="puck" pos="0 0 0.01">
      <joint name="puck_x" type="slide" axis="1 0 0"/>
      <joint name="puck_y" type="slide" axis="0 1 0"/>
      <joint name="puck_z" type="slide" axis="0 0 1"/>
      <joint name="puck_yaw" type="hinge" axis="0 0 1"/>
      <geom name="puck" type="cylinder" size="0.03 0.01" mass="0.1" contype="0" conaffinity="0"
            rgba="0.8 0.1 0.1 1"/>
    </body>
  </worldbody>
  <!-- only puck-table and striker-puck collide; the push is frictionless and inelastic -->
  <contact>
    <pair name="puck_table" geom1="puck" geom2="table" condim="3"
          friction="0.2 0.2 0.005 0.0001 0.0001"/>
    <pair name="striker_puck" geom1="striker" geom2="puck" condim="1" solref="0.005 4"/>
  </contact>
  <!-- critically damped servos: omega = sqrt(kp / m) = 100 rad/s, kv = 2 sqrt(kp m) -->
  <actuator>
    <position name="x" joint="striker_x" kp="5000" kv="100"/>
    <position name="y" joint="striker_y" kp="5000" kv="100"/>
  </actuator>
</mujoco>
