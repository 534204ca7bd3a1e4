<mujoco model="mjslew scene">
  <include file="paper_spacecraft.xml"/>
  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
    <global offwidth="1280" offheight="960"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.12 0.14 0.2" rgb2="0 0 0" width="64" height="64"/>
  </asset>
  <worldbody>
    <light name="top" pos="0 0 30" dir="0 0 -1" directional="true"/>
    <camera name="top" pos="0 0 22" xyaxes="1 0 0 0 1 0" fovy="45"/>
  </worldbody>
</mujoco>
