<!-- The UR5 with its eye-in-hand camera facing a motionless cylinder lying on the floor (radius 0.1 m) (paper §5.1).
     The target body's frame is the scenario's object frame: the cylinder's axis is its y axis through
     its origin (scenarios/cylinder.toml: point [0, 0, 0], direction [0, 1, 0]); its z axis points
     down, so a camera looking straight down with cMo = (0, 0, z_d) sees the axis along its y. -->
<mujoco model="ur5_cylinder">
  <option timestep="0.002" integrator="implicitfast">
    <flag contact="disable"/>
  </option>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
    <quality shadowsize="0" numslices="64"/>
  </visual>
  <asset>
    <material name="floor_matte" rgba="0.22 0.23 0.25 1" specular="0" shininess="0"/>
    <material name="target_white" rgba="0.92 0.92 0.90 1" specular="0" shininess="0" emission="0.75"/>
  </asset>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 3" dir="0 0 -1" castshadow="false" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <!-- the arm stands on a pedestal: its base (the world origin) is 1.0 m above the floor, so the camera
         can look down at the target from 1.0 to 1.5 m (the scenario's distances); the target is placed
         so that the whole 200 s run of scenarios/cylinder.toml (secondary task included) stays in reach -->
    <geom name="floor" type="plane" pos="0 0 -1.0" size="4 4 0.1" material="floor_matte"/>
    <geom name="pedestal" type="cylinder" pos="0 0 -0.5" size="0.07 0.5" material="floor_matte"/>
    <body name="target" pos="0.9 0.75 -0.9" quat="0 0 1 0">
      <!-- axis along the body's y: a MuJoCo cylinder's axis is its z, turned by Rx(-90 deg) -->
      <geom name="target_cylinder" type="cylinder" size="0.1 1.5" pos="0 -0.5 0" quat="0.70710678118 -0.70710678118 0 0" material="target_white"/>
    </body>
  </worldbody>
</mujoco>
