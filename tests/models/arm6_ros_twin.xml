<!-- The MJCF twin of arm6_ros.urdf (same bodies, inertias, joints, limits and drives), written by hand for
     jaxocp's URDF tests: both must give the same dynamics and the same minimum time. -->
<mujoco model="arm6_ros_twin">
  <compiler angle="radian" eulerseq="XYZ" autolimits="true"/>
  <option><flag contact="disable"/></option>
  <custom>
    <numeric name="jaxocp_qd_max" data="2 2 2.5 3 3 3.5"/>
  </custom>
  <worldbody>
    <body name="link1" pos="0 0 0.15" euler="0 0 0">
      <joint name="joint1" axis="0 0 1" range="-3.1 3.1" damping="0.5" actuatorfrcrange="-150 150"/>
      <inertial pos="0 0 0.06" mass="4" fullinertia="0.03 0.03 0.012 0 0 0"/>
      <body name="link2" pos="0 0 0.12" euler="-1.5708 0 0">
        <joint name="joint2" axis="0 0 1" range="-2.2 2.2" damping="0.5" actuatorfrcrange="-150 150"/>
        <inertial pos="0.18 0 0.02" mass="3.2" fullinertia="0.008 0.06 0.058 0.001 0 0"/>
        <body name="link3" pos="0.4 0 0" euler="0 0 0">
          <joint name="joint3" axis="0 0 1" range="-2.6 2.6" damping="0.3" actuatorfrcrange="-80 80"/>
          <inertial pos="0.15 0 0.01" mass="2.1" fullinertia="0.004 0.03 0.029 0 0.0005 0"/>
          <body name="link4" pos="0.35 0 0" euler="1.5708 0 0">
            <joint name="joint4" axis="0 0 1" range="-3.1 3.1" damping="0.1" actuatorfrcrange="-30 30"/>
            <inertial pos="0 0 0.05" mass="1.2" fullinertia="0.004 0.004 0.0015 0 0 0"/>
            <body name="link5" pos="0 0 0.1" euler="-1.5708 0 0">
              <joint name="joint5" axis="0 0 1" range="-2 2" damping="0.1" actuatorfrcrange="-30 30"/>
              <inertial pos="0 0.02 0" mass="0.9" fullinertia="0.002 0.0015 0.002 0 0 0"/>
              <body name="link6" pos="0 0.08 0" euler="-1.5708 0 0">
                <joint name="joint6" axis="0 0 1" range="-3.1 3.1" damping="0.05" actuatorfrcrange="-20 20"/>
                <inertial pos="0 0 0.02" mass="0.4" fullinertia="0.0004 0.0004 0.0003 0 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="joint1_effort" joint="joint1" gear="1" ctrlrange="-150 150"/>
    <motor name="joint2_effort" joint="joint2" gear="1" ctrlrange="-150 150"/>
    <motor name="joint3_effort" joint="joint3" gear="1" ctrlrange="-80 80"/>
    <motor name="joint4_effort" joint="joint4" gear="1" ctrlrange="-30 30"/>
    <motor name="joint5_effort" joint="joint5" gear="1" ctrlrange="-30 30"/>
    <motor name="joint6_effort" joint="joint6" gear="1" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
