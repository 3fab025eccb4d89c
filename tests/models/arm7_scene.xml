<!--
  A cell for the collision-avoidance tests, in MuJoCo Menagerie's scene layout: the capsule test arm
  (arm7_capsules.xml) included, a floor, a table and a box on the table between the two poses of the keyframes
  "left" and "right", which the straight joint-space motion between them passes through. Written for jaxocp.
-->
<mujoco model="arm7_scene">
  <include file="arm7_capsules.xml"/>

  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.05" rgba="0.3 0.3 0.3 1"/>
    <body name="table" pos="0.45 0 0.125">
      <geom name="table_top" type="box" size="0.25 0.6 0.125" rgba="0.6 0.45 0.3 1"/>
    </body>
    <geom name="post" type="cylinder" pos="0.62 0.5 0.4" size="0.03 0.15" rgba="0.2 0.4 0.8 1"/>
    <body name="obstacle" pos="0.47 0 0.4">
      <geom name="box" type="box" size="0.05 0.05 0.15" rgba="0.8 0.2 0.2 1"/>
    </body>
  </worldbody>

  <keyframe>
    <key name="left" qpos="0.8 1.2 0 -1.2 0 1.5 0" ctrl="0.8 1.2 0 -1.2 0 1.5 0"/>
    <key name="right" qpos="-0.8 1.2 0 -1.2 0 1.5 0" ctrl="-0.8 1.2 0 -1.2 0 1.5 0"/>
  </keyframe>
</mujoco>
