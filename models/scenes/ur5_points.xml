<!-- The UR5 with its eye-in-hand camera above four dots, the corners of a square of side 0.2 m lying on the floor
     (paper §3.2.1, the rigid linkage; scenarios/rigid.toml run on the UR5). The target body's frame is the
     scenario's object frame: the dots' faces lie in its plane z = 0 at (+-0.1, +-0.1), and its z axis points
     down, so a camera looking straight down with cMo = (0, 0, z_d) sees them (the body sits nearer the arm than
     in ur5_plane.xml, so that rigid.toml's start, 1.3 m away and turned by 25 degrees, is in reach). Each dot is a disc of radius 12 mm, 2 mm thick behind
     that face, emissive white on the dark floor: the blobs the point tracker measures (vision/points.py). -->
<mujoco model="ur5_points">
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
    <geom name="floor" type="plane" pos="0 0 -1.0" size="4 4 0.1" material="floor_matte"/>
    <geom name="pedestal" type="cylinder" pos="0 0 -0.5" size="0.07 0.5" material="floor_matte"/>
    <body name="target" pos="0.45 0.3 -0.9" quat="0 0 1 0">
      <geom name="dot_0" type="cylinder" pos="-0.1 -0.1 0.001" size="0.012 0.001" material="target_white"/>
      <geom name="dot_1" type="cylinder" pos="0.1 -0.1 0.001" size="0.012 0.001" material="target_white"/>
      <geom name="dot_2" type="cylinder" pos="0.1 0.1 0.001" size="0.012 0.001" material="target_white"/>
      <geom name="dot_3" type="cylinder" pos="-0.1 0.1 0.001" size="0.012 0.001" material="target_white"/>
    </body>
  </worldbody>
</mujoco>
