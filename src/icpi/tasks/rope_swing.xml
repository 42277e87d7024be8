<!-- The scene of the `rope-swing` and `rope-swing-gc` tasks (icpi/tasks/rope_swing.py): a UR5e
     holds a rod, a 25-link rope hangs from the rod's tip (both part of arms/ur5e.xml). The
     arm's base is turned +90 deg about z, so the swing is in the world Y-Z plane. View it with
     `python -m mujoco.viewer --mjcf=rope_swing.xml` (the arm then holds its zero pose; a rollout
     starts from IRP's start pose). Per instance, icpi edits through mujoco.MjSpec the rod length
     (geom "ur5e/rod", site "ur5e/rod_tip", body "ur5e/rope0") and the rope length (bodies, geoms
     "ur5e/rope<i>", site "ur5e/rope_tip"), and for tests the timestep. -->
<mujoco model="rope_swing">
  <compiler angle="radian"/>
  <!-- IRP's air (inertia-box drag); no contacts at all: IRP discarded swings that touched
       anything, and nothing is in the way here. Euler integrates the joints' damping (the
       rope's and the servos' velocity term) implicitly. -->
  <option timestep="0.001" integrator="Euler" density="1.2" viscosity="2e-05">
    <flag contact="disable"/>
  </option>
  <!-- what the renderer sees; none of it takes part in the physics -->
  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
  </visual>
  <asset>
    <model name="ur5e" file="arms/ur5e.xml"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.92 0.94 0.97"
             rgb2="0.55 0.62 0.72" width="256" height="256"/>
  </asset>
  <worldbody>
    <!-- no shadows: software rendering of shadows costs 3-4x per frame -->
    <light pos="0 -1 3" dir="0 0.3 -1" castshadow="false"/>
    <!-- the swing plane face on, from +x: Y from -3.2 to 2.0 m, Z from -1.6 to 2.4 m -->
    <camera name="overview" pos="5.8 -0.6 0.4" xyaxes="0 1 0 0 0 1" fovy="40"/>
    <frame name="ur5e_mount" quat="0.707106781 0 0 0.707106781">
      <attach model="ur5e" body="base" prefix="ur5e/"/>
    </frame>
  </worldbody>
  <sensor>
    <framepos name="rope_tip" objtype="site" objname="ur5e/rope_tip"/>
    <framepos name="rod_tip" objtype="site" objname="ur5e/rod_tip"/>
    <framepos name="node0" objtype="site" objname="ur5e/node0"/>
    <framepos name="node1" objtype="site" objname="ur5e/node1"/>
    <framepos name="node2" objtype="site" objname="ur5e/node2"/>
    <framepos name="node3" objtype="site" objname="ur5e/node3"/>
    <framepos name="node4" objtype="site" objname="ur5e/node4"/>
    <framepos name="node5" objtype="site" objname="ur5e/node5"/>
    <framepos name="node6" objtype="site" objname="ur5e/node6"/>
    <framepos name="node7" objtype="site" objname="ur5e/node7"/>
    <framepos name="node8" objtype="site" objname="ur5e/node8"/>
    <framepos name="node9" objtype="site" objname="ur5e/node9"/>
    <framepos name="node10" objtype="site" objname="ur5e/node10"/>
    <framepos name="node11" objtype="site" objname="ur5e/node11"/>
    <framepos name="node12" objtype="site" objname="ur5e/node12"/>
    <framepos name="node13" objtype="site" objname="ur5e/node13"/>
    <framepos name="node14" objtype="site" objname="ur5e/node14"/>
    <framepos name="node15" objtype="site" objname="ur5e/node15"/>
    <framepos name="node16" objtype="site" objname="ur5e/node16"/>
    <framepos name="node17" objtype="site" objname="ur5e/node17"/>
    <framepos name="node18" objtype="site" objname="ur5e/node18"/>
    <framepos name="node19" objtype="site" objname="ur5e/node19"/>
    <framepos name="node20" objtype="site" objname="ur5e/node20"/>
    <framepos name="node21" objtype="site" objname="ur5e/node21"/>
    <framepos name="node22" objtype="site" objname="ur5e/node22"/>
    <framepos name="node23" objtype="site" objname="ur5e/node23"/>
    <framepos name="node24" objtype="site" objname="ur5e/node24"/>
    <jointpos name="shoulder_pan" joint="ur5e/shoulder_pan"/>
    <jointpos name="shoulder_lift" joint="ur5e/shoulder_lift"/>
    <jointpos name="elbow" joint="ur5e/elbow"/>
    <jointpos name="wrist_1" joint="ur5e/wrist_1"/>
    <jointpos name="wrist_2" joint="ur5e/wrist_2"/>
    <jointpos name="wrist_3" joint="ur5e/wrist_3"/>
  </sensor>
</mujoco>
