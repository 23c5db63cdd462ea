<!--
  A hand-written MJCF arm for tests/test_mjcf_robot.py: masses from geoms (inertiafromgeom,
  density 1000 kg/m^3: capsules and spheres), angles in degrees, a default class that sets
  armature and damping, a slide joint, a joint with a nonzero ref, actuators with gear 2 and
  two actuators on one joint, and a free object that is not part of the robot.
-->
<mujoco model="mjcf_arm">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option gravity="0 0 -9.81"/>
  <default>
    <geom density="1000" contype="0" conaffinity="0"/>
    <default class="arm">
      <joint armature="0.1" damping="0.3"/>
    </default>
  </default>
  <worldbody>
    <body name="base_link" pos="0 0 0.1">
      <geom type="box" size="0.1 0.1 0.05"/>
      <body name="upper" pos="0 0 0.05" euler="0 0 15">
        <joint name="shoulder" class="arm" type="hinge" axis="0 0 1" range="-90 120"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.03"/>
        <body name="fore" pos="0.4 0 0" euler="10 0 30">
          <joint name="elbow" class="arm" type="hinge" axis="0 1 0" pos="0.01 0 0" ref="20"
                 range="-150 150"/>
          <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.025"/>
          <geom type="sphere" pos="0.3 0 0" size="0.04"/>
          <body name="slider" pos="0.3 0 0">
            <joint name="extend" type="slide" axis="1 0.2 0" range="0 0.1" armature="0.01"/>
            <geom type="sphere" size="0.03"/>
            <site name="tip" pos="0.05 0 0.01"/>
          </body>
        </body>
      </body>
    </body>
    <body name="loose_ball" pos="1 1 0.5">
      <freejoint/>
      <geom type="sphere" size="0.05"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="m_shoulder" joint="shoulder" gear="2" ctrlrange="-50 50"/>
    <motor name="m_elbow" joint="elbow" gear="1" ctrlrange="-30 40"/>
    <motor name="m_extend_a" joint="extend" gear="1" ctrlrange="-20 20"/>
    <motor name="m_extend_b" joint="extend" gear="1" ctrlrange="-10 10"/>
  </actuator>
</mujoco>
