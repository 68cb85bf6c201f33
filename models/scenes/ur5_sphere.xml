<!-- The UR5 with its eye-in-hand camera facing a motionless sphere resting on the floor (radius 0.1 m) (paper §5.2).
     The target body's frame is the scenario's object frame: the sphere is centred at its origin
     (scenarios/sphere.toml: center [0, 0, 0]); its axes are those of the cylinder scene (z down). -->
<mujoco model="ur5_sphere">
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
    <!-- the arm stands on a pedestal: its base (the world origin) is 1.3 m above the floor, so the camera
         can look down at the target from 0.8 to 1.7 m (scenarios/sphere.toml's distances, reachable along its whole run) -->
    <geom name="floor" type="plane" pos="0 0 -1.3" size="4 4 0.1" material="floor_matte"/>
    <geom name="pedestal" type="cylinder" pos="0 0 -0.65" size="0.07 0.65" material="floor_matte"/>
    <body name="target" pos="0.2 0 -1.2" quat="0 0 1 0">
      <geom name="target_sphere" type="sphere" size="0.1" material="target_white"/>
    </body>
  </worldbody>
</mujoco>
