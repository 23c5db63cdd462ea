<!--
  The two-link planar arm of Example 2 as an MJCF model for MuJoCo, written from Eq. 48-49 of
  "Fixed-time sliding mode control with disturbance observer and variable exponent coefficient
  for nonlinear systems" (IJOCTA 2025), with the joint names of two_link_arm.urdf beside it, so
  that the MuJoCo plant's mjcf option (a scenario's [system.plant] mjcf, the command's mjcf
  flag) matches its joints to the URDF's.

  * Point masses at the link ends: m1 = 0.5 kg at l1 = 1 m on link 1, m2 = 1.5 kg at l2 = 0.8 m
    on link 2. MuJoCo refuses a moving body without rotational inertia, so each carries
    1e-12 kg m^2 about its centre (M changes by < 1e-11 of its smallest entry, 5 kg m^2).
  * J1 = J2 = 5 kg m^2 of Eq. 49 are joint armature (the diagonal of M only).
  * Links along +x, hinge axes 0 -1 0, gravity 9.8 m/s^2 along -z: a positive angle lifts the
    link from the horizontal, as in the URDF.
  * damping = 0.5 N m s/rad on both joints: the viscous friction of the URDF's default
    perturbation (heavier_link2_with_friction), here a property of the plant itself. No
    frictionloss: Coulomb friction, if wanted, comes from the scenario's perturbation.
  * Hinges without limits (Example 2 gives none). Motors of gear 1 limited to +-1000 N m, above
    the 476 N m peak of Example 2's FTSMC: MuJoCo's actuator limits apply unless the
    scenario's torque limit is stricter.
  * The capsules and spheres are for MuJoCo's own viewer: no mass (explicit inertials) and no
    contacts (contype = conaffinity = 0).
-->
<mujoco model="two_link_arm">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option gravity="0 0 -9.8" timestep="0.001" integrator="implicitfast"/>
  <default>
    <geom contype="0" conaffinity="0"/>
    <joint armature="5" damping="0.5" limited="false"/>
  </default>
  <worldbody>
    <geom name="base" type="box" size="0.1 0.1 0.1" pos="0 0 -0.1" rgba="0.35 0.35 0.38 1"/>
    <body name="link1" pos="0 0 0">
      <joint name="joint1" type="hinge" axis="0 -1 0"/>
      <inertial pos="1 0 0" mass="0.5" diaginertia="1e-12 1e-12 1e-12"/>
      <geom type="capsule" fromto="0 0 0 1 0 0" size="0.025" rgba="0.20 0.45 0.80 1"/>
      <geom type="sphere" pos="1 0 0" size="0.06" rgba="0.15 0.15 0.15 1"/>
      <body name="link2" pos="1 0 0">
        <joint name="joint2" type="hinge" axis="0 -1 0"/>
        <inertial pos="0.8 0 0" mass="1.5" diaginertia="1e-12 1e-12 1e-12"/>
        <geom type="capsule" fromto="0 0 0 0.8 0 0" size="0.02" rgba="0.90 0.50 0.15 1"/>
        <geom type="sphere" pos="0.8 0 0" size="0.08" rgba="0.15 0.15 0.15 1"/>
        <site name="end_effector" pos="0.8 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="motor1" joint="joint1" gear="1" ctrllimited="true" ctrlrange="-1000 1000"/>
    <motor name="motor2" joint="joint2" gear="1" ctrllimited="true" ctrlrange="-1000 1000"/>
  </actuator>
</mujoco>
