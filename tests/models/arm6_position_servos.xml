<!--
  A 6-joint test arm with `position` servos (kp, forcerange), in the style of Menagerie's UR-type arms (jaxocp's
  own model, not a real robot): joint ranges of +-2 pi, one wrist joint limited through the joint's
  actuatorfrcrange instead of the actuator's forcerange, frictionloss on the base joint (dropped with a warning),
  gravity compensation on the wrist bodies, a mesh geom without its file, a "home" keyframe. No velocity limits:
  they are passed by the user (--qd-max).
-->
<mujoco model="arm6">
  <compiler angle="radian" meshdir="meshes" autolimits="true"/>
  <default>
    <default class="arm6">
      <joint axis="0 1 0" range="-6.2832 6.2832" armature="0.05" damping="0.5"/>
      <position ctrlrange="-6.2832 6.2832" kp="2000" kv="200" forcerange="-150 150"/>
      <default class="wrist">
        <position forcerange="-28 28"/>
      </default>
      <default class="visual">
        <geom type="mesh" contype="0" conaffinity="0" group="2"/>
      </default>
    </default>
  </default>
  <asset>
    <mesh name="shoulder" file="shoulder.obj"/>
  </asset>
  <worldbody>
    <body name="base" childclass="arm6" pos="0 0 0">
      <inertial mass="4.0" pos="0 0 0" diaginertia="0.0044 0.0044 0.0072"/>
      <body name="shoulder_link" pos="0 0 0.163">
        <inertial mass="3.7" pos="0 0 0" diaginertia="0.0103 0.0103 0.0067"/>
        <joint name="shoulder_pan" axis="0 0 1" frictionloss="0.3"/>
        <geom mesh="shoulder" class="visual"/>
        <body name="upper_arm" pos="0 0.138 0" quat="1 0 1 0">
          <inertial mass="8.39" pos="0 0 0.2125" diaginertia="0.1338 0.1338 0.0151"/>
          <joint name="shoulder_lift"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.425" size="0.05" contype="0" conaffinity="0" mass="0"/>
          <body name="forearm" pos="0 -0.131 0.425">
            <inertial mass="2.275" pos="0 0 0.196" diaginertia="0.0312 0.0312 0.004"/>
            <joint name="elbow" range="-3.1416 3.1416"/>
            <body name="wrist1" pos="0 0 0.392" quat="1 0 1 0" gravcomp="1">
              <inertial mass="1.219" pos="0 0.127 0" diaginertia="0.0025 0.0025 0.0021"/>
              <joint name="wrist1" actuatorfrcrange="-28 28"/>
              <body name="wrist2" pos="0 0.127 0" gravcomp="1">
                <inertial mass="1.219" pos="0 0 0.1" diaginertia="0.0025 0.0025 0.0021"/>
                <joint name="wrist2" axis="0 0 1"/>
                <body name="wrist3" pos="0 0 0.1" gravcomp="1">
                  <inertial mass="0.1889" pos="0 0.0771 0" quat="1 0 0 1" diaginertia="0.000132 0.0000991 0.0000991"/>
                  <joint name="wrist3"/>
                  <body name="payload" pos="0 0.1 0">
                    <inertial mass="0" pos="0 0 0" diaginertia="0 0 0"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position class="arm6" name="shoulder_pan" joint="shoulder_pan"/>
    <position class="arm6" name="shoulder_lift" joint="shoulder_lift"/>
    <position class="arm6" name="elbow" joint="elbow" ctrlrange="-3.1416 3.1416"/>
    <position class="arm6" name="wrist1" joint="wrist1" forcelimited="false"/>
    <position class="wrist" name="wrist2" joint="wrist2"/>
    <position class="wrist" name="wrist3" joint="wrist3"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="-1.5708 -1.5708 1.5708 -1.5708 -1.5708 0" ctrl="-1.5708 -1.5708 1.5708 -1.5708 -1.5708 0"/>
  </keyframe>
</mujoco>
