<!--
  Manutec r3, DFVLR model 2 (R3M2): the three main axes with the wrist locked.

  Data: Otter's R3M2SI (DFVLR model 2 of the Manutec r3, 1988) as translated in PSOPT's examples/manutec.
  Used by Xiong, Ding & Chen (2022), Table 1.

  Frames: z up, gravity -9.81 m/s^2 along z. q1 about z; q2 about the horizontal x axis through the origin (on
  axis 1); arm 2 points along its own z (vertical at q2 = 0); joint 3 at (0, 0, 0.5) m about x; the load point
  is at 0.98 m along arm 3. Inertias are about each body's CoM in the body frame (kg m^2).

  Drives: rotor inertia Im = 1.3e-3 kg m^2, gear ratios r = (-105, 210, 60), 1.2 N m/V motor constant, so the
  joint torque is (-126 u1, 252 u2, 72 u3) N m for motor voltages |u| <= 7.5 V (ctrl = voltage in V).
  Rotor kinetic energy 1/2 Im [(r1 qd1)^2 + (r2 qd2)^2 + (r3 qd3 + qd2)^2]:
    * joint 1 armature Im r1^2 = 14.3325 kg m^2;
    * rotor 3 is carried by arm 2: the fixed tendon "rotor3" = q2 + 60 q3 with armature Im adds Im r3^2 = 4.68
      to M33, the coupling Im r3 = 0.078 to M23 and Im = 0.0013 to M22;
    * R3M2SI drops that last Im on M22, so joint 2's armature is Im r2^2 - Im = 57.33 - 0.0013 = 57.3287.
  Constraints (contact, joint limits, ctrl clamping) are disabled: the time-optimal NLP enforces the bounds.
  Custom numeric "jaxocp_qd_max" carries the joint speed limits (rad/s) that MJCF has no field for.
-->
<mujoco model="manutec_r3m2">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81" timestep="0.0005" integrator="RK4">
    <flag contact="disable" limit="disable" equality="disable" frictionloss="disable" clampctrl="disable"/>
  </option>

  <custom>
    <numeric name="jaxocp_qd_max" data="3.0 1.5 5.2"/>
  </custom>

  <worldbody>
    <body name="arm1">
      <joint name="q1" type="hinge" axis="0 0 1" range="-2.97 2.97" armature="14.3325"/>
      <!-- only Izz = 1.16 matters (arm 1 turns about z with its CoM on the axis); Ixx, Iyy chosen to be valid -->
      <inertial pos="0 0 0" mass="1" diaginertia="0.6 0.6 1.16"/>
      <body name="arm2">
        <joint name="q2" type="hinge" axis="1 0 0" range="-2.01 2.01" armature="57.3287"/>
        <!-- fullinertia = Ixx Iyy Izz Ixy Ixz Iyz -->
        <inertial pos="0.172 0 0.205" mass="56.5" fullinertia="2.58 2.73 0.64 0 -0.46 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.06" contype="0" conaffinity="0" mass="0"/>
        <body name="arm3" pos="0 0 0.5">
          <joint name="q3" type="hinge" axis="1 0 0" range="-2.86 2.86"/>
          <inertial pos="0.028 0 0.202" mass="60.3" fullinertia="5.41 5.60 0.39 0 0.33 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.98" size="0.05" contype="0" conaffinity="0" mass="0"/>
          <!-- point load at the load point; its mass (kg) is the traced payload parameter -->
          <body name="payload" pos="0 0 0.98">
            <inertial pos="0 0 0" mass="0" diaginertia="0 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <fixed name="rotor3" armature="0.0013">
      <joint joint="q2" coef="1"/>
      <joint joint="q3" coef="60"/>
    </fixed>
  </tendon>

  <actuator>
    <motor name="u1" joint="q1" gear="-126" ctrlrange="-7.5 7.5"/>
    <motor name="u2" joint="q2" gear="252" ctrlrange="-7.5 7.5"/>
    <motor name="u3" joint="q3" gear="72" ctrlrange="-7.5 7.5"/>
  </actuator>
</mujoco>
