<!-- The UR5 with its eye-in-hand camera above a planar mesh: one equilateral triangle (side 0.4 m) lying on
     the floor (paper §3.2.5, plane/plane contact; scenarios/plane.toml). The target body's frame is the
     scenario's object frame: the triangle's face is the plane z = 0 with the vertices of scenarios/plane.toml,
     and its z axis points down, so a camera looking straight down with cMo = (0, 0, z_d) sees the face
     (placed nearer the arm than in ur5_cylinder.xml, so that the start at 1.25 m is in reach). The triangle is a prism 2 mm thick behind that face,
     emissive white on the dark floor: its three sides are the step edges the segment tracker follows. -->
<mujoco model="ur5_plane">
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
    <material name="target_white" rgba="0.92 0.92 0.90 1" specular="0" shininess="0" emission="0.75"/>
    <mesh name="triangle" vertex="-0.2 -0.11547 0  0.2 -0.11547 0  0 0.23094 0
                                  -0.2 -0.11547 0.002  0.2 -0.11547 0.002  0 0.23094 0.002"/>
  </asset>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 3" dir="0 0 -1" castshadow="false" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <geom name="floor" type="plane" pos="0 0 -1.0" size="4 4 0.1" material="floor_matte"/>
    <geom name="pedestal" type="cylinder" pos="0 0 -0.5" size="0.07 0.5" material="floor_matte"/>
    <body name="target" pos="0.6 0.45 -0.9" quat="0 0 1 0">
      <geom name="target_triangle" type="mesh" mesh="triangle" material="target_white"/>
    </body>
  </worldbody>
</mujoco>
