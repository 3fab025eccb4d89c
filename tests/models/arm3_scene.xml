<!--
  A small cell for the ipm's collision tests: a 3-joint arm (yaw, shoulder, elbow; torque motors) with capsule
  collision geoms, a floor and a post in front of it that the straight joint-space motion between the keyframes
  "left" and "right" sweeps the forearm through. Small enough that the JAX interior point compiles it in about a
  minute on two cores. Written for jaxocp.
-->
<mujoco model="arm3_scene">
  <compiler angle="radian" autolimits="true"/>

  <custom>
    <numeric name="jaxocp_qd_max" data="6.0 2.0 3.0"/>
  </custom>

  <default>
    <joint damping="0.5" armature="0.05" range="-2.8 2.8"/>
    <geom type="capsule" rgba="0.9 0.5 0.2 1"/>
    <motor ctrllimited="true"/>
  </default>

  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.05" rgba="0.3 0.3 0.3 1"/>
    <geom name="post" type="box" pos="0.5 0 0.2" size="0.04 0.04 0.2" rgba="0.8 0.2 0.2 1"/>
    <body name="link1" pos="0 0 0.5">
      <inertial mass="2.0" pos="0 0 -0.1" diaginertia="0.02 0.02 0.004"/>
      <joint name="yaw" axis="0 0 1"/>
      <geom name="column" fromto="0 0 -0.38 0 0 -0.05" size="0.05"/>
      <body name="link2">
        <inertial mass="1.5" pos="0.2 0 0" diaginertia="0.002 0.022 0.022"/>
        <joint name="shoulder" axis="0 1 0" range="-1.5 1.5"/>
        <geom name="upper_arm" fromto="0.05 0 0 0.4 0 0" size="0.035"/>
        <body name="link3" pos="0.4 0 0">
          <inertial mass="1.0" pos="0.15 0 0" diaginertia="0.001 0.009 0.009"/>
          <joint name="elbow" axis="0 1 0" range="-2.5 2.5"/>
          <geom name="forearm" fromto="0.04 0 0 0.3 0 0" size="0.03"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="yaw" joint="yaw" ctrlrange="-30 30"/>
    <motor name="shoulder" joint="shoulder" ctrlrange="-40 40"/>
    <motor name="elbow" joint="elbow" ctrlrange="-15 15"/>
  </actuator>

  <keyframe>
    <key name="left" qpos="0.9 0.3 0.8"/>
    <key name="right" qpos="-0.9 0.3 0.8"/>
  </keyframe>
</mujoco>
