<!--
  The PyramidGrasp table scene: a floor, a table whose top is at z = 0.75 m, a Kinect v1
  looking straight down from 0.8 m above the table and an overview camera for videos. The
  robot (grasp_env.robots: the gantry gripper, robots/gantry/gantry.xml, by default), its home keyframe
  and the objects are added at run time (grasp_env.scene.build_scene).
-->
<mujoco model="pyramid_grasp_scene">
  <compiler angle="radian" autolimits="true"/>

  <!-- Elliptic cones with impratio 10 stop the slow slip of held objects (measured: a held
       box slid 11 mm in the hold with pyramidal cones, 0.8 mm with these). -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <visual>
    <!-- The offscreen buffer (offwidth, offheight) is sized to the Kinect frame by the
         scene builder (grasp_env/scene.py), from the one description of that camera. -->
    <!-- Shadows are the main cost of software rendering (8 ms vs 48 ms a frame): the key
         light casts them for the overview camera, and the env's Kinect renderer turns
         them off. No multisampling: a Kinect does not antialias, and MSAA would blend
         depth across object edges (and it costs ~40% of a frame). -->
    <quality shadowsize="1024" offsamples="0"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.05 0.05 0.05"/>
    <!-- Kinect near mode ranges 0.4-3.0 m; the clip planes bracket that. -->
    <map znear="0.05" zfar="4"/>
  </visual>

  <asset>
    <!-- A tiled floor, 50 cm tiles with grout lines. -->
    <texture name="floor" type="2d" builtin="checker" rgb1="0.42 0.41 0.39"
             rgb2="0.38 0.37 0.35" mark="edge" markrgb="0.25 0.25 0.25" width="256"
             height="256"/>
    <material name="floor" texture="floor" texrepeat="6 6" reflectance="0.05"/>
    <!-- Table tops (tools/make_textures.py writes the images; texuniform: one image a
         metre). "table" is the default look; grasp_env.randomization switches the top
         between all four and tints it. -->
    <texture name="table_wood_light" type="2d" file="textures/table_wood_light.png"/>
    <texture name="table_wood_dark" type="2d" file="textures/table_wood_dark.png"/>
    <texture name="table_laminate_grey" type="2d" file="textures/table_laminate_grey.png"/>
    <texture name="table_laminate_white" type="2d" file="textures/table_laminate_white.png"/>
    <material name="table" texture="table_wood_light" texuniform="true" texrepeat="1 1"
              specular="0.2" shininess="0.3" reflectance="0"/>
    <material name="table_wood_dark" texture="table_wood_dark" texuniform="true"
              texrepeat="1 1" specular="0.2" shininess="0.3" reflectance="0"/>
    <material name="table_laminate_grey" texture="table_laminate_grey" texuniform="true"
              texrepeat="1 1" specular="0.3" shininess="0.5" reflectance="0"/>
    <material name="table_laminate_white" texture="table_laminate_white" texuniform="true"
              texrepeat="1 1" specular="0.3" shininess="0.5" reflectance="0"/>
  </asset>

  <default>
    <default class="table">
      <geom type="box" condim="4" friction="0.8 0.01 0.0001" material="table"/>
    </default>
    <default class="table_leg">
      <geom type="cylinder" size="0.025 0.365" contype="0" conaffinity="0"
            rgba="0.35 0.3 0.25 1"/>
    </default>
  </default>

  <worldbody>
    <!-- bulbradius softens the shadow's edge. -->
    <light name="key" pos="0.3 -0.4 2.6" dir="-0.1 0.15 -1" diffuse="0.6 0.6 0.6"
           castshadow="true" bulbradius="0.15"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="floor"/>

    <!-- Table: 1.2 x 0.9 m top, 4 cm thick, top surface at z = 0.75. From 0.8 m the Kinect
         sees 0.98 x 0.73 m of it, so the whole (jittered) image is table. -->
    <body name="table" pos="0 0 0.73">
      <geom name="table_top" class="table" size="0.6 0.45 0.02"/>
      <geom class="table_leg" pos="0.55 0.4 -0.385"/>
      <geom class="table_leg" pos="-0.55 0.4 -0.385"/>
      <geom class="table_leg" pos="0.55 -0.4 -0.385"/>
      <geom class="table_leg" pos="-0.55 -0.4 -0.385"/>
    </body>

    <!--
      Kinect v1, 0.8 m above the table, looking down (MuJoCo cameras look along their -z
      axis); image up is world +y. Its field of view is set by the scene builder from the
      camera's intrinsics (grasp_env.sensors.kinect.KINECT_V1: 640x480, fx = fy = 525 px,
      so fovy = 2 atan(240 / 525) = 49.1343 degrees). The env jitters this pose slightly at
      every reset.
    -->
    <camera name="kinect" pos="0 0 1.55" quat="1 0 0 0"/>

    <!-- Overview camera for rgb_array renders and execution videos. -->
    <camera name="overview" pos="0.85 -0.85 1.45" xyaxes="0.707 0.707 0 -0.38 0.38 0.843"
            fovy="45"/>
  </worldbody>

</mujoco>
