<!-- The scene of the `roll-gc` task (icpi/tasks/roll.py): a Franka Panda with a block tool
     stands at the world origin behind the foot cushion of a 9-ft billiards table and strikes
     the cue ball; a fixed camera above the table ("top") sees the whole playing surface.
     View it with `python -m mujoco.viewer --mjcf=roll.xml` (the arm then holds its zero pose;
     a rollout drives it with its joint servos). The physical constants below are written here
     for viewing; icpi/tasks/roll.py writes its own (the same, tested) into the spec. -->
<mujoco model="roll">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" gravity="0 0 -9.81"/>
  <size memory="8M"/>
  <visual>
    <global offwidth="640" offheight="360"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>
  <asset>
    <model name="panda" file="arms/panda_block.xml"/>
    <material name="cloth" rgba="0.05 0.42 0.2 1" specular="0" shininess="0"/>
    <material name="cushion" rgba="0.03 0.3 0.14 1" specular="0" shininess="0"/>
    <material name="rail" rgba="0.35 0.2 0.1 1" specular="0.1" shininess="0.1"/>
    <!-- emissive: the ball looks evenly white from the camera, whatever the lighting -->
    <material name="cue_ball" rgba="0.95 0.95 0.92 1" specular="0" shininess="0"
              emission="0.6"/>
  </asset>
  <worldbody>
    <light name="lamp" pos="1.37 0 2.0" dir="0 0 -1" directional="true" diffuse="0.5 0.5 0.5"
           castshadow="false"/>
    <!-- the tracking camera: 1.5 m above the centre of the playing surface, looking straight
         down, image right = +x (away from the robot), image up = +y; 55 deg vertical field
         of view; icpi renders it at 640 x 360 pixels -->
    <camera name="top" pos="1.37 0 1.5" xyaxes="1 0 0 0 1 0" fovy="55"/>
    <camera name="overview" pos="-0.55 -1.25 1.15"
            xyaxes="0.5924 -0.8057 0 0.3855 0.2835 0.8781" fovy="45"/>
    <!-- table-plane coordinates (m) are world x-y shifted by this site: x away from the robot -->
    <site name="table_origin" pos="0.3 0 0" size="0.005" rgba="1 1 1 0"/>
    <!-- the cloth: its top is the world plane z = 0; playing surface 2.54 x 1.27 m (WPA 9-ft
         table), from world x = 0.1 (foot cushion) to 2.64 (head cushion), y = -0.635 to
         0.635 -->
    <geom name="cloth" type="plane" pos="1.37 0 0" size="1.27 0.635 0.01" material="cloth"
          contype="0" conaffinity="0"/>
    <!-- cushions: their faces bound the playing surface; nose 36 mm above the cloth (0.63 of
         the ball's diameter), so the ball meets their vertical faces at its equator -->
    <geom name="cushion_foot" type="box" pos="0.075 0 0.018" size="0.025 0.66 0.018"
          material="cushion" contype="0" conaffinity="0"/>
    <geom name="cushion_head" type="box" pos="2.665 0 0.018" size="0.025 0.66 0.018"
          material="cushion" contype="0" conaffinity="0"/>
    <geom name="cushion_left" type="box" pos="1.37 0.66 0.018" size="1.32 0.025 0.018"
          material="cushion" contype="0" conaffinity="0"/>
    <geom name="cushion_right" type="box" pos="1.37 -0.66 0.018" size="1.32 0.025 0.018"
          material="cushion" contype="0" conaffinity="0"/>
    <!-- wooden rails around the cushions (visual only) -->
    <geom type="box" pos="0.0 0 0.025" size="0.05 0.735 0.025" material="rail" contype="0"
          conaffinity="0"/>
    <geom type="box" pos="2.74 0 0.025" size="0.05 0.735 0.025" material="rail" contype="0"
          conaffinity="0"/>
    <geom type="box" pos="1.37 0.735 0.025" size="1.42 0.05 0.025" material="rail"
          contype="0" conaffinity="0"/>
    <geom type="box" pos="1.37 -0.735 0.025" size="1.42 0.05 0.025" material="rail"
          contype="0" conaffinity="0"/>
    <attach model="panda" body="link0" prefix="panda/"/>
    <!-- the cue ball: 57.2 mm across, 0.17 kg, free; it starts resting at table-plane
         (0.1, 0), world (0.4, 0) -->
    <body name="ball" pos="0.4 0 0.0286">
      <freejoint name="ball"/>
      <geom name="ball" type="sphere" size="0.0286" mass="0.17" material="cue_ball"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <!-- Only the ball collides: with the cloth (condim 6: sliding, torsional and rolling
       friction), with the block (frictionless, overdamped: an inelastic push) and with the
       cushions (frictionless, bouncy). Friction coefficients: sliding 0.2; torsional and rolling in metres
       (torque per newton of normal force), see roll.py. -->
  <contact>
    <pair name="ball_cloth" geom1="ball" geom2="cloth" condim="6" solref="0.005 1"
          friction="0.2 0.2 0.0003335 0.0004004 0.0004004"/>
    <pair name="tool_ball" geom1="panda/tool" geom2="ball" condim="1" solref="0.005 2"/>
    <pair name="ball_cushion_foot" geom1="ball" geom2="cushion_foot" condim="1"
          solref="0.02 0.15"/>
    <pair name="ball_cushion_head" geom1="ball" geom2="cushion_head" condim="1"
          solref="0.02 0.15"/>
    <pair name="ball_cushion_left" geom1="ball" geom2="cushion_left" condim="1"
          solref="0.02 0.15"/>
    <pair name="ball_cushion_right" geom1="ball" geom2="cushion_right" condim="1"
          solref="0.02 0.15"/>
  </contact>
</mujoco>
