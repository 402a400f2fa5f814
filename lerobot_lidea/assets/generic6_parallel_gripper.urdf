<?xml version="1.0"?>
<!--
  A generic 6-DoF arm (pan, three pitch joints, a roll and a final pitch: no real product) with a parallel
  gripper, written for lerobot_lidea to show that the policy serves an arm other than the Rizon 4
  (policy option robot_description=builtin:generic6_parallel_gripper, tests/test_second_arm.py).
  Collision = visual = primitives; reach about 1 m; at q = 0 the arm stands upright along the base z axis.

  What LIDEA needs of any robot description (docs/policy.md): a link `tcp` (origin between the pads, z =
  approach), and a parallel gripper driven by `finger_joint` (each pad's displacement from the centre line,
  so opening width = 2 * finger_joint, here in [0, 0.08] m) with `right_finger_joint` mimicking it. The
  other actuated joints are the arm's, in this file's order: the order of `observation.joints` and the raw
  `<joint>.pos` features.
-->
<robot name="generic6_parallel_gripper">
  <material name="blue"><color rgba="0.2 0.35 0.7 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.17 1"/></material>

  <link name="base_link">
    <visual><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.07" length="0.1"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.07" length="0.1"/></geometry></collision>
  </link>

  <link name="shoulder">
    <visual><origin xyz="0 0 0.06"/><geometry><cylinder radius="0.06" length="0.12"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0 0 0.06"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></collision>
  </link>
  <joint name="shoulder_pan" type="revolute">
    <parent link="base_link"/><child link="shoulder"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3.1416" upper="3.1416" effort="150" velocity="2.0"/>
  </joint>

  <link name="upper_arm">
    <visual><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.05" length="0.4"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.05" length="0.4"/></geometry></collision>
  </link>
  <joint name="shoulder_lift" type="revolute">
    <parent link="shoulder"/><child link="upper_arm"/>
    <origin xyz="0 0 0.12"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="150" velocity="2.0"/>
  </joint>

  <link name="forearm">
    <visual><origin xyz="0 0 0.175"/><geometry><cylinder radius="0.04" length="0.35"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0 0 0.175"/><geometry><cylinder radius="0.04" length="0.35"/></geometry></collision>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0 0 0.4"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="100" velocity="2.5"/>
  </joint>

  <link name="wrist_1_link">
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.035" length="0.08"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.035" length="0.08"/></geometry></collision>
  </link>
  <joint name="wrist_1" type="revolute">
    <parent link="forearm"/><child link="wrist_1_link"/>
    <origin xyz="0 0 0.35"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="30" velocity="3.0"/>
  </joint>

  <link name="wrist_2_link">
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.035" length="0.08"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.035" length="0.08"/></geometry></collision>
  </link>
  <joint name="wrist_2" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 0 0.08"/><axis xyz="0 0 1"/>
    <limit lower="-3.1416" upper="3.1416" effort="30" velocity="3.0"/>
  </joint>

  <link name="wrist_3_link">
    <visual><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.03" length="0.04"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.03" length="0.04"/></geometry></collision>
  </link>
  <joint name="wrist_3" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0 0.08"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="30" velocity="3.0"/>
  </joint>

  <link name="flange"/>
  <joint name="wrist_3_to_flange" type="fixed">
    <parent link="wrist_3_link"/><child link="flange"/>
    <origin xyz="0 0 0.04"/>
  </joint>

  <!-- Gripper base: z = approach, x = opening direction. -->
  <link name="gripper_base">
    <visual><origin xyz="0 0 0.03"/><geometry><box size="0.1 0.05 0.06"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.03"/><geometry><box size="0.1 0.05 0.06"/></geometry></collision>
  </link>
  <joint name="flange_to_gripper" type="fixed">
    <parent link="flange"/><child link="gripper_base"/>
    <origin xyz="0 0 0"/>
  </joint>

  <!-- Each finger: a 10 x 20 x 50 mm pad whose inner face is at x = +-finger_joint. -->
  <link name="left_finger">
    <visual><origin xyz="0.005 0 0.085"/><geometry><box size="0.01 0.02 0.05"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0.005 0 0.085"/><geometry><box size="0.01 0.02 0.05"/></geometry></collision>
  </link>
  <joint name="finger_joint" type="prismatic">
    <parent link="gripper_base"/><child link="left_finger"/>
    <origin xyz="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.04" effort="100" velocity="0.1"/>
  </joint>
  <link name="right_finger">
    <visual><origin xyz="-0.005 0 0.085"/><geometry><box size="0.01 0.02 0.05"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="-0.005 0 0.085"/><geometry><box size="0.01 0.02 0.05"/></geometry></collision>
  </link>
  <joint name="right_finger_joint" type="prismatic">
    <parent link="gripper_base"/><child link="right_finger"/>
    <origin xyz="0 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.04" effort="100" velocity="0.1"/>
    <mimic joint="finger_joint" multiplier="1" offset="0"/>
  </joint>

  <!-- TCP between the pads' centres; y = closing axis (towards the left pad), as in the bundled Rizon 4. -->
  <link name="tcp"/>
  <joint name="gripper_to_tcp" type="fixed">
    <parent link="gripper_base"/><child link="tcp"/>
    <origin xyz="0 0 0.085" rpy="0 0 -1.5707963"/>
  </joint>
</robot>
