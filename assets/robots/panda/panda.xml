<!--
  Franka Emika Panda: the 7-DoF arm with its parallel-jaw hand (two fingers, 4 cm each,
  8 cm stroke). Derived from the Apache-2.0 model in gymnasium-robotics 1.4.2
  (kitchen_franka/franka_assets, after Vikash Kumar's github.com/vikashplus/franka); see
  README.md in this folder for what was changed and why, and LICENSE.

  Kinematics, joint ranges, link masses and the meshes are the source's. The base
  (link0) sits at this model's origin with its x axis pointing forward; the scene
  builder mounts it (grasp_env/robots/panda.py). The TCP site "tcp" is the point midway
  between the two pad centres.
-->
<mujoco model="panda">
  <compiler angle="radian" autolimits="true" meshdir="meshes"/>

  <default>
    <default class="panda">
      <!-- Menagerie's panda: armature 0.1, light damping; the servos do the rest. -->
      <joint axis="0 0 1" armature="0.1" damping="1"/>
      <!-- contype 2 / conaffinity 1: the arm collides with the table, objects and floor
           (contype 1, conaffinity 1) but never with itself. -->
      <default class="visual">
        <geom type="mesh" contype="0" conaffinity="0" group="2" density="0"
              material="white"/>
      </default>
      <default class="collision">
        <geom type="mesh" contype="2" conaffinity="1" group="3" rgba="0.5 0.6 0.7 0.4"/>
      </default>
      <!-- Menagerie's panda gains: kp 4500 / 3500 / 2000, kv a tenth, torque limits of
           the real arm (87 N m for joints 1-4, 12 N m for 5-7). -->
      <default class="big">
        <position kp="4500" kv="450" forcerange="-87 87"/>
      </default>
      <default class="mid">
        <position kp="3500" kv="350" forcerange="-87 87"/>
      </default>
      <default class="small">
        <position kp="2000" kv="200" forcerange="-12 12"/>
      </default>
      <default class="finger">
        <joint type="slide" axis="0 1 0" range="0 0.04" armature="0.01" damping="1"/>
        <!-- The project's pad (assets/robots/gantry/gantry.xml): condim 4, friction 1, stiff contact,
             priority 1 so its friction wins. -->
        <default class="pad">
          <geom type="box" size="0.0105 0.005 0.009" condim="4" friction="1.0 0.02 0.0001"
                solref="0.004 1" solimp="0.95 0.99 0.001" priority="1" contype="2"
                conaffinity="1" group="3" rgba="0.15 0.15 0.15 1"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <material name="white" rgba="0.93 0.93 0.92 1" specular="0.3" shininess="0.4"/>
    <material name="dark" rgba="0.2 0.2 0.22 1" specular="0.3" shininess="0.4"/>
    <mesh name="link0_collision" file="collision/link0.stl"/>
    <mesh name="link1_collision" file="collision/link1.stl"/>
    <mesh name="link2_collision" file="collision/link2.stl"/>
    <mesh name="link3_collision" file="collision/link3.stl"/>
    <mesh name="link4_collision" file="collision/link4.stl"/>
    <mesh name="link5_collision" file="collision/link5.stl"/>
    <mesh name="link6_collision" file="collision/link6.stl"/>
    <mesh name="link7_collision" file="collision/link7.stl"/>
    <mesh name="hand_collision" file="collision/hand.stl"/>
    <mesh name="link0_visual" file="visual/link0.stl"/>
    <mesh name="link1_visual" file="visual/link1.stl"/>
    <mesh name="link2_visual" file="visual/link2.stl"/>
    <mesh name="link3_visual" file="visual/link3.stl"/>
    <mesh name="link4_visual" file="visual/link4.stl"/>
    <mesh name="link5_visual" file="visual/link5.stl"/>
    <mesh name="link6_visual" file="visual/link6.stl"/>
    <mesh name="link7_visual" file="visual/link7.stl"/>
    <mesh name="hand_visual" file="visual/hand.stl"/>
    <mesh name="finger_visual" file="visual/finger.stl"/>
  </asset>

  <worldbody>
    <body name="link0" childclass="panda">
      <geom class="visual" mesh="link0_visual"/>
      <geom class="collision" mesh="link0_collision" mass="2.91242"/>
      <body name="link1" pos="0 0 0.333" gravcomp="1">
        <joint name="joint1" range="-2.8973 2.8973"/>
        <geom class="visual" mesh="link1_visual"/>
        <geom class="collision" mesh="link1_collision" mass="2.7063"/>
        <body name="link2" quat="0.707107 -0.707107 0 0" gravcomp="1">
          <joint name="joint2" range="-1.7628 1.7628"/>
          <geom class="visual" mesh="link2_visual"/>
          <geom class="collision" mesh="link2_collision" mass="2.73046"/>
          <body name="link3" pos="0 -0.316 0" quat="0.707107 0.707107 0 0" gravcomp="1">
            <joint name="joint3" range="-2.8973 2.8973"/>
            <geom class="visual" mesh="link3_visual"/>
            <geom class="collision" mesh="link3_collision" mass="2.04104"/>
            <body name="link4" pos="0.0825 0 0" quat="0.707107 0.707107 0 0"
                  gravcomp="1">
              <joint name="joint4" range="-3.0718 -0.4"/>
              <geom class="visual" mesh="link4_visual"/>
              <geom class="collision" mesh="link4_collision" mass="2.08129"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="0.707107 -0.707107 0 0"
                    gravcomp="1">
                <joint name="joint5" range="-2.8973 2.8973"/>
                <geom class="visual" mesh="link5_visual"/>
                <geom class="collision" mesh="link5_collision" mass="3.00049"/>
                <!-- The source's frame of link 6 (euler 1.57 0 1.57) and its shifted range. -->
                <body name="link6" euler="1.57 0 1.57" gravcomp="1">
                  <joint name="joint6" range="-1.6573 2.1127"/>
                  <geom class="visual" mesh="link6_visual"/>
                  <geom class="collision" mesh="link6_collision" mass="1.3235"/>
                  <body name="link7" pos="0.088 0 0" euler="1.57 0 0.7854" gravcomp="1">
                    <joint name="joint7" range="-2.8973 2.8973"/>
                    <geom class="visual" mesh="link7_visual" material="dark"/>
                    <geom class="collision" mesh="link7_collision" mass="0.2"/>
                    <!-- The hand on the flange (0.107 m), turned -45 degrees as on the arm. -->
                    <body name="hand" pos="0 0 0.107" quat="0.92388 0 0 -0.382683"
                          gravcomp="1">
                      <geom class="visual" mesh="hand_visual"/>
                      <geom class="collision" mesh="hand_collision" mass="0.81909"/>
                      <!-- TCP: midway between the pad centres, 0.1034 m below the flange
                           (Franka's own TCP offset). Its axes are the gantry hand's: x
                           towards the left finger (the hand's y), z from the fingers to the
                           palm, so a top-down grasp at yaw psi is the frame Rz(psi). -->
                      <site name="tcp" pos="0 0 0.1034" quat="0 0.707107 0.707107 0" size="0.005"
                            rgba="1 0 0 0" group="4"/>
                      <!-- Each finger's joint position is its pad's inner face's distance
                           from the TCP (the fingers touch at 0). -->
                      <body name="left_finger" pos="0 0 0.0584" gravcomp="1">
                        <inertial pos="-1.57863e-05 0.0118731 0.0434103"
                                  quat="0.705868 0.0310348 -0.0314925 0.706962" mass="0.0927059"
                                  diaginertia="6.57134e-05 6.09611e-05 1.09932e-05"/>
                        <joint name="left_finger" class="finger"/>
                        <geom class="visual" mesh="finger_visual" material="dark"/>
                        <!-- The finger above the pad (the source's capsule stack), as one box as thick
                             as the pad: the footprint the grasp rule plans with. -->
                        <geom name="left_finger_collision" type="box"
                              size="0.0105 0.005 0.018" pos="0 0.005 0.018" contype="2"
                              conaffinity="1" group="3" rgba="0.5 0.6 0.7 0.4"/>
                        <geom name="left_pad" class="pad" pos="0 0.005 0.045"/>
                      </body>
                      <body name="right_finger" pos="0 0 0.0584" gravcomp="1">
                        <inertial pos="1.57863e-05 -0.0118731 0.0434103"
                                  quat="0.705868 -0.0310348 0.0314925 0.706962" mass="0.0927059"
                                  diaginertia="6.57134e-05 6.09611e-05 1.09932e-05"/>
                        <joint name="right_finger" class="finger" axis="0 -1 0"/>
                        <geom class="visual" mesh="finger_visual" quat="0 0 0 1"
                              material="dark"/>
                        <geom name="right_finger_collision" type="box"
                              size="0.0105 0.005 0.018" pos="0 -0.005 0.018" contype="2"
                              conaffinity="1" group="3" rgba="0.5 0.6 0.7 0.4"/>
                        <geom name="right_pad" class="pad" pos="0 -0.005 0.045"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Menagerie's hand: one actuator on a "split" tendon, the fingers kept symmetric by a
       joint equality. The grip servo is the project's (assets/robots/gantry/gantry.xml): kp 2000,
       30 N limit, commanded closed so it saturates into a force controller. -->
  <tendon>
    <fixed name="split">
      <joint joint="left_finger" coef="0.5"/>
      <joint joint="right_finger" coef="0.5"/>
    </fixed>
  </tendon>

  <equality>
    <joint joint1="left_finger" joint2="right_finger" solref="0.005 1"
           solimp="0.95 0.99 0.001"/>
  </equality>

  <actuator>
    <position name="joint1" class="big" joint="joint1"
              ctrlrange="-2.8973 2.8973"/>
    <position name="joint2" class="big" joint="joint2"
              ctrlrange="-1.7628 1.7628"/>
    <position name="joint3" class="mid" joint="joint3"
              ctrlrange="-2.8973 2.8973"/>
    <position name="joint4" class="mid" joint="joint4" ctrlrange="-3.0718 -0.4"/>
    <position name="joint5" class="small" joint="joint5"
              ctrlrange="-2.8973 2.8973"/>
    <position name="joint6" class="small" joint="joint6"
              ctrlrange="-1.6573 2.1127"/>
    <position name="joint7" class="small" joint="joint7"
              ctrlrange="-2.8973 2.8973"/>
    <position name="grip" tendon="split" kp="2000" dampratio="1" forcerange="-30 30"
              ctrlrange="0 0.04"/>
  </actuator>
</mujoco>
