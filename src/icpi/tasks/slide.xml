<!-- The scene of the `slide` and `slide-gc` tasks (icpi/tasks/slide.py): a Franka Panda with a
     cylindrical tool stands at the world origin, a planar puck lies on a table in front of it.
     View it with `python -m mujoco.viewer --mjcf=slide.xml` (the arm then holds its zero pose;
     a rollout drives it with its joint servos). Per instance, icpi edits through mujoco.MjSpec:
     the puck radius (geom "puck"), the puck-table friction (pair "puck_table"), and for tests the
     timestep, the integrator and the servo gains. -->
<mujoco model="slide">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" gravity="0 0 -9.81"/>
  <size memory="4M"/>
  <!-- what the renderer sees; none of it takes part in the physics -->
  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
  </visual>
  <asset>
    <model name="panda" file="arms/panda.xml"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.62 0.52 0.42" rgb2="0.55 0.45 0.35"
             width="512" height="512"/>
    <material name="table" texture="grid" texrepeat="30 30"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.85 0.88 0.92"
             rgb2="0.45 0.5 0.58" width="256" height="256"/>
  </asset>
  <worldbody>
    <!-- no shadows: software rendering of shadows costs 3-4x per frame -->
    <light pos="0.4 0 2" dir="0 0 -1" castshadow="false"/>
    <!-- the table from the robot's right, looking down at 37 deg: x from -0.5 to 1.8 m -->
    <camera name="overview" pos="0.65 -1.6 1.2" xyaxes="1 0 0 0 0.6 0.8" fovy="50"/>
    <geom name="table" type="plane" size="6 6 0.01" contype="0" conaffinity="0"
          material="table"/>
    <attach model="panda" body="link0" prefix="panda/"/>
    <!-- The puck's frame is the table-plane origin: its slide joints are table-plane
         coordinates (m), x pointing away from the robot. It moves in the plane only (a
         free-joint cylinder hops between its rims). 1400 kg/m^3: acetal. -->
    <body name="puck" pos="0.3 0 0">
      <joint name="puck_x" type="slide" axis="1 0 0"/>
      <joint name="puck_y" type="slide" axis="0 1 0"/>
      <joint name="puck_z" type="slide" axis="0 0 1"/>
      <joint name="puck_yaw" type="hinge" axis="0 0 1"/>
      <geom name="puck" type="cylinder" size="0.035 0.01" density="1400" contype="0"
            conaffinity="0" rgba="0.8 0.1 0.1 1"/>
    </body>
  </worldbody>
  <!-- Only tool-puck and puck-table collide. The tool-puck contact is frictionless (condim 1:
       tool friction pushed the puck vertically and made it hop) and overdamped (time constant
       5 ms, damping ratio 4: an inelastic push; the default 0.02 1 re-contacts and jumps, and
       with damping ratio 2 the puck left a fast push 3 % faster than the tool, to be caught
       again near the stop on a slippery table: a 4 % timestep sensitivity). -->
  <contact>
    <pair name="puck_table" geom1="puck" geom2="table" condim="3"
          friction="0.012 0.012 0.005 0.0001 0.0001"/>
    <pair name="tool_puck" geom1="panda/tool" geom2="puck" condim="1" solref="0.005 4"/>
  </contact>
  <!-- observation only: the tool's contact centre (how well the arm follows the line) -->
  <sensor>
    <framepos name="tool" objtype="site" objname="panda/tool_contact"/>
  </sensor>
</mujoco>
