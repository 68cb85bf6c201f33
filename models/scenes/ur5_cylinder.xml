<!-- The UR5 with its eye-in-hand camera facing a motionless cylinder lying on the floor (paper §5.1).
     The target body's frame is the scenario's object frame: the cylinder's axis is its y axis through
     its origin (scenarios/cylinder.toml: point [0, 0, 0], direction [0, 1, 0]); its z axis points
     down, so a camera looking straight down with cMo = (0, 0, z_d) sees the axis along its y. -->
<mujoco model="ur5_cylinder">
  <include file="../ur5/ur5.xml"/>
  <option timestep="0.002" integrator="implicitfast">
    <flag contact="disable"/>
  </option>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
    <quality shadowsize="0"/>
  </visual>
  <asset>
    <material name="floor_matte" rgba="0.22 0.23 0.25 1" specular="0" shininess="0"/>
    <material name="target_white" rgba="0.92 0.92 0.90 1" specular="0" shininess="0" emission="0.4"/>
  </asset>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 3" dir="0 0 -1" castshadow="false" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <geom name="floor" type="plane" size="3 3 0.1" material="floor_matte"/>
    <body name="target" pos="0.55 0.1 0.04" quat="0 0 1 0">
      <!-- axis along the body's y: a MuJoCo cylinder's axis is its z, turned by Rx(-90 deg) -->
      <geom name="target_cylinder" type="cylinder" size="0.04 0.7" quat="0.70710678118 -0.70710678118 0 0" material="target_white"/>
    </body>
  </worldbody>
</mujoco>
