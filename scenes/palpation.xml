<!-- World of the palpation scenes: physics options, light, floor, camera, the arm
     mount and the tissue body. tissuesim.scene attaches an arm (models/psm or an
     example-robot-data arm) at "arm_mount", an indenter (models/indenters) at the
     arm's "attachment" site, and sizes the tissue patch; nothing of models/ is
     repeated here. The tissue surface is the plane z = 0 (tissuesim.frames). -->
<mujoco model="palpation">
  <compiler angle="radian" autolimits="true"/>
  <!-- 1 ms: the haptic rate. implicitfast treats the servos' damping implicitly.
       Newton: CG was 10-15 % faster but diverged with the arm against the MuJoCo-contact
       tissue's stiff contact (solimp 0.9999). Islands off: they cost more than they save
       there (545 vs 730 us a 32 x 32 step, measured). Every consumer of the scene (the
       session, the Gymnasium env, scene export) reads these from here. -->
  <option timestep="0.001" integrator="implicitfast" solver="Newton">
    <flag island="disable"/>
  </option>
  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.25 0.3" rgb2="0.3 0.35 0.4" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
    <material name="tissue" rgba="0.75 0.35 0.35 1"/>
  </asset>
  <worldbody>
    <light name="top" pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    <!-- floor: touched by the indenter, never by tissue nodes (contype 0, conaffinity 1) -->
    <geom name="floor" type="plane" size="1 1 0.05" pos="0 0 -0.03" material="grid" contype="0" conaffinity="1"/>
    <camera name="side" pos="0.25 -0.25 0.12" xyaxes="0.707 0.707 0 -0.2 0.2 0.96"/>
    <site name="arm_mount" pos="0 0 0.1" size="0.002"/>
    <body name="tissue">
      <!-- patch placeholder: a block whose top face is the tissue surface at z = 0 -->
      <geom name="patch" type="box" size="0.01 0.01 0.015" pos="0 0 -0.015" material="tissue" contype="0" conaffinity="1"/>
    </body>
  </worldbody>
</mujoco>
