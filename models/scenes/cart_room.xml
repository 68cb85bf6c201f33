<!-- The cart of paper §5.3 in the corner of a room (vservo_sim.sim.cart; scenarios/wall_following.toml,
     scenarios/corner.toml). The world frame is the object frame (body "target", at the origin):
     - floor z = 0; wall A is the plane y = 0 (the room is y < 0), running along x; wall B is the plane
       x = 0 (the room is x < 0); they meet at the vertical corner edge x = y = 0;
     - skirting boards SKIRT_T = 0.01 m thick and SKIRT_H = 0.1 m high at the foot of both walls.
     Grey levels (flat: the materials are emissive and the lights add nothing): floor 0.45, boards 0.10,
     wall A 0.85, wall B 0.62, background 0. So the image edges are
     - the foot of board A on the floor: the line y = -0.01, z = 0 along x;
     - the top of board A against wall A: the line y = 0, z = 0.1 along x (the board's top face is dark too);
     - the corner edge between walls A and B: the segment x = y = 0, z from 0.1 (board top) to 1.6 (wall top). -->
<mujoco model="cart_room">
  <include file="../cart/cart.xml"/>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0 0 0" diffuse="0 0 0" specular="0 0 0"/>
    <quality shadowsize="0"/>
  </visual>
  <asset>
    <material name="room_floor" rgba="0.45 0.45 0.45 1" emission="1" specular="0" shininess="0"/>
    <material name="room_board" rgba="0.10 0.10 0.10 1" emission="1" specular="0" shininess="0"/>
    <material name="room_wall_a" rgba="0.85 0.85 0.85 1" emission="1" specular="0" shininess="0"/>
    <material name="room_wall_b" rgba="0.62 0.62 0.62 1" emission="1" specular="0" shininess="0"/>
  </asset>
  <worldbody>
    <light name="room_light" directional="true" pos="0 0 3" dir="0 0 -1" castshadow="false" diffuse="0.4 0.4 0.4" specular="0 0 0"/>
    <body name="target" pos="0 0 0">
      <geom name="floor" type="plane" pos="-4 -4 0" size="6 6 0.1" material="room_floor" contype="0" conaffinity="0"/>
      <geom name="wall_a" type="box" pos="-4 0.05 0.8" size="4 0.05 0.8" material="room_wall_a" contype="0" conaffinity="0"/>
      <geom name="wall_b" type="box" pos="0.05 -4 0.8" size="0.05 4 0.8" material="room_wall_b" contype="0" conaffinity="0"/>
      <geom name="board_a" type="box" pos="-4 -0.005 0.05" size="4 0.005 0.05" material="room_board" contype="0" conaffinity="0"/>
      <geom name="board_b" type="box" pos="-0.005 -4 0.05" size="0.005 4 0.05" material="room_board" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>
