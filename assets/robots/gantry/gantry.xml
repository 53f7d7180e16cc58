<!--
  A parallel-jaw gripper on a Cartesian gantry: slide x, slide y, slide z, hinge yaw.
  The chain is anchored at the table centre, so joint z is the height of the tool
  centre point (TCP, the point midway between the pad centres) above the table top.
  Gantry rails are not drawn: they would sit outside the Kinect's view anyway.

  Numbers measured to hold 25/25 lifts of a box and a cylinder:
  - pads: boxes 4 cm long (across the closing axis) x 1 cm thick x 3 cm tall,
    condim 4, friction 1, stiff solref/solimp, priority 1 so their friction wins;
  - fingers: slide joints 0 to 5 cm each (opening up to 10 cm), armature 0.01, damping 1,
    kept symmetric by a joint equality; one position actuator on the "split" tendon
    (0.5 q_left + 0.5 q_right = half the opening), kp 2000, force limit 30 N, commanded
    fully closed so it saturates into a ~15 N-per-pad force controller;
  - gantry: force-limited position servos (kp 4000, critical damping), gravity compensation.
-->
<mujoco model="gantry_gripper">
  <default>
    <default class="gantry">
      <joint type="slide" armature="0.1" damping="5" limited="true"/>
      <position kp="4000" dampratio="1" forcelimited="true" forcerange="-300 300"
                ctrllimited="true"/>
    </default>
    <default class="finger">
      <joint type="slide" range="0 0.05" armature="0.01" damping="1" limited="true"/>
    </default>
    <default class="pad">
      <geom type="box" size="0.005 0.02 0.015" condim="4" friction="1.0 0.02 0.0001"
            solref="0.004 1" solimp="0.95 0.99 0.001" priority="1" group="3"
            rgba="0.15 0.15 0.15 1"/>
    </default>
    <default class="link_visual">
      <geom type="box" contype="0" conaffinity="0" group="2" density="0"
            rgba="0.55 0.57 0.6 1"/>
    </default>
  </default>

  <worldbody>
    <!-- The gantry frame sits on the table top; "pos" is set to the table top by scene.xml. -->
    <body name="gantry_x" pos="0 0 0.75" gravcomp="1">
      <inertial pos="0 0 0" mass="2" diaginertia="0.01 0.01 0.01"/>
      <joint name="x" class="gantry" axis="1 0 0" range="-0.4 0.4"/>
      <body name="gantry_y" gravcomp="1">
        <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
        <joint name="y" class="gantry" axis="0 1 0" range="-0.4 0.55"/>
        <body name="gantry_z" gravcomp="1">
          <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
          <joint name="z" class="gantry" axis="0 0 1" range="0 0.6"/>
          <body name="hand" gravcomp="1">
            <inertial pos="0 0 0.07" mass="0.6" diaginertia="0.002 0.002 0.002"/>
            <joint name="yaw" type="hinge" axis="0 0 1" range="-1.75 1.75" armature="0.1"
                   damping="5" limited="true"/>
            <site name="tcp" pos="0 0 0" size="0.005" rgba="1 0 0 0" group="4"/>
            <!-- Palm: collides, so a grasp that descends onto the object is caught. -->
            <geom name="palm" type="box" pos="0 0 0.08" size="0.07 0.03 0.012" group="3"
                  rgba="0.3 0.3 0.32 1"/>
            <geom class="link_visual" pos="0 0 0.08" size="0.07 0.03 0.012"/>
            <geom class="link_visual" type="cylinder" pos="0 0 0.14" size="0.02 0.05"/>
            <body name="left_finger" gravcomp="1">
              <inertial pos="0.005 0 0.03" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
              <joint name="left_finger" class="finger" axis="1 0 0"/>
              <geom name="left_pad" class="pad" pos="0.005 0 0"/>
              <geom class="link_visual" pos="0.005 0 0.0425" size="0.005 0.02 0.0275"/>
            </body>
            <body name="right_finger" gravcomp="1">
              <inertial pos="-0.005 0 0.03" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
              <joint name="right_finger" class="finger" axis="-1 0 0"/>
              <geom name="right_pad" class="pad" pos="-0.005 0 0"/>
              <geom class="link_visual" pos="-0.005 0 0.0425" size="0.005 0.02 0.0275"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="left_finger" body2="right_finger"/>
    <exclude body1="hand" body2="left_finger"/>
    <exclude body1="hand" body2="right_finger"/>
  </contact>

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
    <position name="x" class="gantry" joint="x" ctrlrange="-0.4 0.4"/>
    <position name="y" class="gantry" joint="y" ctrlrange="-0.4 0.55"/>
    <!-- z is softer (100 N) so a descent onto an obstacle stalls instead of crushing it. -->
    <position name="z" class="gantry" joint="z" ctrlrange="0 0.6" forcerange="-100 100"/>
    <position name="yaw" joint="yaw" kp="50" dampratio="1" forcelimited="true"
              forcerange="-20 20" ctrllimited="true" ctrlrange="-1.75 1.75"/>
    <position name="grip" tendon="split" kp="2000" dampratio="1" forcelimited="true"
              forcerange="-30 30" ctrllimited="true" ctrlrange="0 0.05"/>
  </actuator>
</mujoco>
