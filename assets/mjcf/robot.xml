<!--
  tdrl_mj robot: a holonomic gantry base with a lift and a two-finger parallel gripper.

  Frame: the base origin is its centre on the floor (z = 0); +y is north, +x is east. The base
  joints are two horizontal slides (base_x, base_y) whose qpos are the world x, y of the base
  centre when the robot is attached at the world origin (mjcf.py does so). There is no rotation
  joint, so the heading is held by construction and never drifts.

  Gantry (why): the gold sits on the floor of a cell and the robot must be able to stand over
  it. The base is therefore an open frame, four corner posts joined by a top plate at
  z = 0.18..0.20 m, well above the 4 cm gold cube, with the gripper hanging in the middle.
  The base footprint is 0.34 m x 0.34 m (68 % of the default 0.5 m cell), leaving 8 cm to every
  wall face when centred in a cell. The posts float 1 cm above the floor: the base has no
  vertical joint, so it needs no wheels and never touches the floor.

  Collision bits (contype / conaffinity; a pair collides when either's contype meets the
  other's conaffinity):
      1  walls   (world, set by mjcf.py)   collide with the base frame
      2  floor   (world, set by mjcf.py)   collides with the gold
      4  base frame (posts, plate)          collides with walls only, so it passes over gold
      8  fingers                            collide with the gold only
     16  gold    (set by mjcf.py)           collides with floor and fingers
  The lift carriage and cosmetic parts are visual only (contype = conaffinity = 0).

  Actuators (pid with slewmax): each servo's position setpoint is rate limited inside MuJoCo
  (an activation state holds the effective setpoint), so a primitive writes one target and
  the setpoint ramps in C without per-step Python. forcerange bounds every actuator force,
  which also bounds how hard the base can push a wall.

  Masses: base 4.8 kg, lift carriage 0.3 kg, fingers 0.05 kg each. Lift and fingers are
  gravity-compensated (gravcomp), as a counterbalanced lift would be, so their servos hold
  position without steady-state sag.

  Sensors: site "sensor" at the base centre (0.10 m up), and a ring of 16 rangefinders
  range_00..range_15 on sites 8 cm from the centre at z = 0.10 m (above the gold, below the
  0.3 m walls), pointing outward horizontally. range_00 points 11.25 degrees east of north
  and the ring goes clockwise in 22.5 degree steps. The half-step offset is deliberate: from
  a cell centre a ray along an axis or a diagonal runs exactly along wall faces or through
  wall corners, where a robot settled a micrometre off centre reads either side of the
  corner; offset rays never pass through lattice points, so the reading is stable.
  Rangefinders ignore geoms of their own body (the base frame) by MuJoCo's rule.
-->
<mujoco model="tdrl_robot">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="frame">
      <geom type="box" contype="4" conaffinity="1" rgba="0.25 0.3 0.4 1" friction="0.5 0.005 0.0001"/>
    </default>
    <default class="visual">
      <geom type="box" contype="0" conaffinity="0" rgba="0.6 0.6 0.65 1" mass="0"/>
    </default>
    <default class="finger">
      <geom type="box" contype="8" conaffinity="16" condim="4" friction="1.2 0.01 0.001"
            rgba="0.85 0.4 0.2 1"/>
      <joint type="slide" axis="1 0 0" range="0 0.035" damping="0.5" armature="0.05"/>
    </default>
    <default class="ray">
      <site size="0.005" rgba="1 0.5 0 0.5" group="4"/>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0">
      <joint name="base_x" type="slide" axis="1 0 0" armature="0.05"/>
      <joint name="base_y" type="slide" axis="0 1 0" armature="0.05"/>
      <!-- corner posts: z 0.01 .. 0.18 -->
      <geom name="post_ne" class="frame" size="0.015 0.015 0.085" pos=" 0.155  0.155 0.095" mass="0.45"/>
      <geom name="post_nw" class="frame" size="0.015 0.015 0.085" pos="-0.155  0.155 0.095" mass="0.45"/>
      <geom name="post_se" class="frame" size="0.015 0.015 0.085" pos=" 0.155 -0.155 0.095" mass="0.45"/>
      <geom name="post_sw" class="frame" size="0.015 0.015 0.085" pos="-0.155 -0.155 0.095" mass="0.45"/>
      <!-- top plate joining the posts above gold height: z 0.18 .. 0.20 -->
      <geom name="plate" class="frame" size="0.17 0.17 0.01" pos="0 0 0.19" mass="3.0"/>
      <!-- lift guide (cosmetic) -->
      <geom name="guide" class="visual" size="0.012 0.012 0.03" pos="0 0 0.23"/>
      <site name="sensor" pos="0 0 0.1" size="0.01" rgba="0 1 0 0.5" group="4"/>
      <site name="range_site_00" class="ray" pos="0.0156072 0.0784628 0.1" zaxis="0.19509 0.980785 0"/>
      <site name="range_site_01" class="ray" pos="0.0444456 0.0665176 0.1" zaxis="0.55557 0.83147 0"/>
      <site name="range_site_02" class="ray" pos="0.0665176 0.0444456 0.1" zaxis="0.83147 0.55557 0"/>
      <site name="range_site_03" class="ray" pos="0.0784628 0.0156072 0.1" zaxis="0.980785 0.19509 0"/>
      <site name="range_site_04" class="ray" pos="0.0784628 -0.0156072 0.1" zaxis="0.980785 -0.19509 0"/>
      <site name="range_site_05" class="ray" pos="0.0665176 -0.0444456 0.1" zaxis="0.83147 -0.55557 0"/>
      <site name="range_site_06" class="ray" pos="0.0444456 -0.0665176 0.1" zaxis="0.55557 -0.83147 0"/>
      <site name="range_site_07" class="ray" pos="0.0156072 -0.0784628 0.1" zaxis="0.19509 -0.980785 0"/>
      <site name="range_site_08" class="ray" pos="-0.0156072 -0.0784628 0.1" zaxis="-0.19509 -0.980785 0"/>
      <site name="range_site_09" class="ray" pos="-0.0444456 -0.0665176 0.1" zaxis="-0.55557 -0.83147 0"/>
      <site name="range_site_10" class="ray" pos="-0.0665176 -0.0444456 0.1" zaxis="-0.83147 -0.55557 0"/>
      <site name="range_site_11" class="ray" pos="-0.0784628 -0.0156072 0.1" zaxis="-0.980785 -0.19509 0"/>
      <site name="range_site_12" class="ray" pos="-0.0784628 0.0156072 0.1" zaxis="-0.980785 0.19509 0"/>
      <site name="range_site_13" class="ray" pos="-0.0665176 0.0444456 0.1" zaxis="-0.83147 0.55557 0"/>
      <site name="range_site_14" class="ray" pos="-0.0444456 0.0665176 0.1" zaxis="-0.55557 0.83147 0"/>
      <site name="range_site_15" class="ray" pos="-0.0156072 0.0784628 0.1" zaxis="-0.19509 0.980785 0"/>
      <!-- robot camera: 0.9 m above the base (above any wall, so never occluded by the wall
           behind the robot), tilted 15 degrees to look north; heading never changes. -->
      <camera name="robot" mode="fixed" pos="0 -0.2 0.9" xyaxes="1 0 0 0 0.966 0.259" fovy="75"/>

      <!-- lift carriage: palm at z 0.16 when raised (qpos 0), down to 0.16 - 0.075 -->
      <body name="lift" pos="0 0 0.16" gravcomp="1">
        <joint name="lift" type="slide" axis="0 0 1" range="-0.075 0" damping="2" armature="0.05"/>
        <geom name="palm" class="visual" size="0.065 0.022 0.008" mass="0.3" rgba="0.7 0.7 0.75 1"/>
        <geom name="mast" class="visual" size="0.008 0.008 0.04" pos="0 0 0.045"/>
        <site name="grip" pos="0 0 -0.06" size="0.006" rgba="1 1 0 0.5" group="4"/>
        <!-- fingers: inner faces at x = -/+0.046 when open (qpos 0); closing moves them inward.
             Each finger spans z -0.088 .. -0.008 below the palm. -->
        <body name="finger_left" pos="-0.052 0 -0.048" gravcomp="1">
          <joint name="finger_left" class="finger" axis="1 0 0"/>
          <geom name="finger_left" class="finger" size="0.006 0.015 0.04" mass="0.05"/>
        </body>
        <body name="finger_right" pos="0.052 0 -0.048" gravcomp="1">
          <joint name="finger_right" class="finger" axis="-1 0 0"/>
          <geom name="finger_right" class="finger" size="0.006 0.015 0.04" mass="0.05"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Gains here equal the SimConfig defaults; mjcf.build_model writes the configured
         values over them (kp, damping ratio, slewmax, forcerange), so the config is the one
         source of truth. Base: ~5.3 kg moving mass, kp 25000 N/m (natural frequency ~69
         rad/s), critically damped, setpoint slewed at 1.6 m/s, force limited to 200 N. -->
    <pid name="base_x" joint="base_x" input="pos" kp="25000" dampratio="1" slewmax="1.6"
         forcerange="-200 200"/>
    <pid name="base_y" joint="base_y" input="pos" kp="25000" dampratio="1" slewmax="1.6"
         forcerange="-200 200"/>
    <pid name="lift" joint="lift" input="pos" kp="3000" dampratio="1" slewmax="1.0"
         forcerange="-60 60" ctrlrange="-0.075 0"/>
    <!-- fingers: the squeeze on the gold is kp x (remaining closing travel), at most 8 N -->
    <pid name="finger_left" joint="finger_left" input="pos" kp="800" dampratio="1" slewmax="0.4"
         forcerange="-8 8" ctrlrange="0 0.035"/>
    <pid name="finger_right" joint="finger_right" input="pos" kp="800" dampratio="1"
         slewmax="0.4" forcerange="-8 8" ctrlrange="0 0.035"/>
  </actuator>

  <sensor>
    <rangefinder name="range_00" site="range_site_00"/>
    <rangefinder name="range_01" site="range_site_01"/>
    <rangefinder name="range_02" site="range_site_02"/>
    <rangefinder name="range_03" site="range_site_03"/>
    <rangefinder name="range_04" site="range_site_04"/>
    <rangefinder name="range_05" site="range_site_05"/>
    <rangefinder name="range_06" site="range_site_06"/>
    <rangefinder name="range_07" site="range_site_07"/>
    <rangefinder name="range_08" site="range_site_08"/>
    <rangefinder name="range_09" site="range_site_09"/>
    <rangefinder name="range_10" site="range_site_10"/>
    <rangefinder name="range_11" site="range_site_11"/>
    <rangefinder name="range_12" site="range_site_12"/>
    <rangefinder name="range_13" site="range_site_13"/>
    <rangefinder name="range_14" site="range_site_14"/>
    <rangefinder name="range_15" site="range_site_15"/>
  </sensor>
</mujoco>
