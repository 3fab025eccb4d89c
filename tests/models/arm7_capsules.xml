<!--
  The 7-joint test arm (arm7_menagerie_style.xml) with capsule and sphere collision geoms instead of its absent
  collision meshes, for the collision-avoidance tests (arm7_scene.xml places it in a cell). Written for jaxocp.
  Below, the original description:
  A 7-joint test arm written in MuJoCo Menagerie's conventions (jaxocp's own model, not a real robot):
  `general` PD servos with biastype="affine" and forcerange, joint damping and armature in a default class,
  autolimits, an elbow whose range lies entirely below zero, a wrist joint whose range lies almost entirely above
  zero, visual and collision mesh geoms whose files are not shipped (assets/ does not exist), explicit inertials,
  a "home" keyframe, a tool body that carries the payload, and the joint speed limits (rad/s) in the custom numeric
  jaxocp_qd_max (MJCF has no field for them).
-->
<mujoco model="arm7_capsules">
  <compiler angle="radian" meshdir="assets" autolimits="true"/>
  <option integrator="implicit"/>

  <custom>
    <numeric name="jaxocp_qd_max" data="2.2 2.2 2.6 2.6 3.0 3.0 3.0"/>
  </custom>

  <default>
    <default class="arm7">
      <joint armature="0.1" damping="1" axis="0 0 1" range="-2.8 2.8"/>
      <general dyntype="none" biastype="affine" ctrlrange="-2.8 2.8" forcerange="-80 80"/>
      <default class="visual">
        <geom type="mesh" contype="0" conaffinity="0" group="2"/>
      </default>
      <default class="collision">
        <geom type="capsule" group="3" rgba="0.9 0.5 0.2 0.4"/>
      </default>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="64" height="64" rgb1=".2 .3 .4" rgb2=".1 .2 .3"/>
    <material name="metal" rgba="0.8 0.8 0.85 1"/>
    <mesh name="base_v" file="base.obj"/>
    <mesh name="link1_v" file="link1.obj"/>
    <mesh name="link2_v" file="link2.obj"/>
    <mesh name="link3_v" file="link3.obj"/>
    <mesh name="link4_v" file="link4.obj"/>
    <mesh name="link5_v" file="link5.obj"/>
    <mesh name="link6_v" file="link6.obj"/>
    <mesh name="link7_v" file="link7.obj"/>
      </asset>

  <worldbody>
    <light name="top" pos="0 0 2"/>
    <body name="base" childclass="arm7">
      <inertial mass="2.5" pos="0 0 0.05" diaginertia="0.01 0.01 0.008"/>
      <geom mesh="base_v" material="metal" class="visual"/>
      <geom name="base_c" class="collision" fromto="0 0 0 0 0 0.12" size="0.07"/>
      <body name="link1" pos="0 0 0.3">
        <inertial mass="4.2" pos="0 -0.02 -0.06" fullinertia="0.05 0.05 0.012 0 0 0.004"/>
        <joint name="joint1"/>
        <geom mesh="link1_v" class="visual"/>
        <body name="link2">
          <inertial mass="3.9" pos="0 0.03 0.12" fullinertia="0.04 0.038 0.01 0 0 -0.003"/>
          <joint name="joint2" axis="0 1 0" range="-1.75 1.75"/>
          <geom mesh="link2_v" class="visual"/>
          <geom name="link2_c" class="collision" fromto="0 0 0 0 0 0.32" size="0.05"/>
          <body name="link3" pos="0 0 0.32">
            <inertial mass="3.1" pos="0.03 0.01 0.05" fullinertia="0.03 0.03 0.009 -0.002 0.003 0.001"/>
            <joint name="joint3"/>
            <geom mesh="link3_v" class="visual"/>
            <body name="link4" pos="0.08 0 0.1">
              <inertial mass="2.8" pos="-0.04 0 0.12" fullinertia="0.025 0.022 0.01 0.001 -0.002 0.002"/>
              <joint name="joint4" axis="0 1 0" range="-3.05 -0.07"/>
              <geom mesh="link4_v" class="visual"/>
              <geom name="link4_c" class="collision" fromto="0 0 0 -0.08 0 0.3" size="0.045"/>
              <body name="link5" pos="-0.08 0 0.3">
                <inertial mass="1.3" pos="0 0.03 -0.04" fullinertia="0.012 0.01 0.004 0 0 0.001"/>
                <joint name="joint5"/>
                <geom mesh="link5_v" class="visual"/>
                <body name="link6">
                  <inertial mass="1.5" pos="0.05 0 0.01" fullinertia="0.004 0.006 0.006 0 -0.001 0"/>
                  <joint name="joint6" axis="0 1 0" range="-0.02 3.75"/>
                  <geom mesh="link6_v" class="visual"/>
                  <geom name="link6_c" class="collision" fromto="0 0 0 0.09 0 0.05" size="0.04"/>
                  <body name="link7" pos="0.09 0 0.05">
                    <inertial mass="0.7" pos="0 0 0.05" fullinertia="0.004 0.004 0.002 0 0 0"/>
                    <joint name="joint7"/>
                    <geom mesh="link7_v" class="visual"/>
                    <geom name="link7_c" class="collision" fromto="0 0 0 0 0 0.11" size="0.035"/>
                    <body name="tool" pos="0 0 0.11">
                      <inertial mass="0.2" pos="0 0 0.02" diaginertia="2e-4 2e-4 1e-4"/>
                      <site name="attachment_site"/>
                      <geom name="tool_c" class="collision" type="sphere" pos="0 0 0.03" size="0.04"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- the wrist's capsules meet where link5 (no geom) joins them, as real arms' meshes do -->
    <exclude body1="link4" body2="link6"/>
    <exclude body1="link4" body2="link7"/>
  </contact>

  <actuator>
    <general class="arm7" name="actuator1" joint="joint1" gainprm="4000" biasprm="0 -4000 -400"/>
    <general class="arm7" name="actuator2" joint="joint2" gainprm="4000" biasprm="0 -4000 -400" ctrlrange="-1.75 1.75"/>
    <general class="arm7" name="actuator3" joint="joint3" gainprm="3000" biasprm="0 -3000 -300" forcerange="-60 60"/>
    <general class="arm7" name="actuator4" joint="joint4" gainprm="3000" biasprm="0 -3000 -300" ctrlrange="-3.05 -0.07" forcerange="-60 60"/>
    <general class="arm7" name="actuator5" joint="joint5" gainprm="1500" biasprm="0 -1500 -150" forcerange="-15 15"/>
    <general class="arm7" name="actuator6" joint="joint6" gainprm="1500" biasprm="0 -1500 -150" ctrlrange="-0.02 3.75" forcerange="-15 15"/>
    <general class="arm7" name="actuator7" joint="joint7" gainprm="1500" biasprm="0 -1500 -150" forcerange="-12 12"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0.2 0 -1.6 0 1.9 0.8" ctrl="0 0.2 0 -1.6 0 1.9 0.8"/>
    <key name="ready" qpos="0.9 -0.4 0.6 -2.2 -0.5 2.6 -0.6" ctrl="0.9 -0.4 0.6 -2.2 -0.5 2.6 -0.6"/>
  </keyframe>
</mujoco>
