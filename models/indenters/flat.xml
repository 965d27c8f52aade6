<!-- Flat square punch (thesis section 4.1.3: a flat indenter larger than the sample).
     Frame: origin at the arm's attachment site, +z is the pressing direction; the
     punch face is the plane z = length. tissuesim.indenters sets the face size
     (it may be larger than the tissue patch) and the length. Aluminium, 2700 kg/m^3
     (handbook value); MuJoCo computes the mass from the geoms. -->
<mujoco model="flat_punch">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="indenter">
      <geom density="2700" rgba="0.55 0.6 0.7 1" condim="1" priority="1" solref="0.002 1" solimp="0.9999 0.9999 0.00001"/>
    </default>
  </default>
  <worldbody>
    <body name="indenter">
      <geom name="stem" class="indenter" type="cylinder" size="0.002 0.0025" pos="0 0 0.0025" contype="0" conaffinity="0"/>
      <geom name="face" class="indenter" type="box" size="0.015 0.015 0.0025" pos="0 0 0.0075"/>
      <!-- force/torque sensor frame at the attachment (the tool side of the indenter) -->
      <site name="ft" pos="0 0 0" size="0.001"/>
      <site name="tcp" pos="0 0 0.01" size="0.001"/>
    </body>
  </worldbody>
</mujoco>
