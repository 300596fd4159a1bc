<?xml version="1.0"?>
<robot name="kitchen_manipulator">
  <material name="body">
    <color rgba="0.85 0.85 0.88 1"/>
  </material>
  <material name="dark">
    <color rgba="0.15 0.15 0.17 1"/>
  </material>
  <material name="arm">
    <color rgba="0.35 0.45 0.65 1"/>
  </material>
  <material name="sensor">
    <color rgba="0.9 0.4 0.1 1"/>
  </material>
  <link name="odom">
  </link>
  <joint name="base_joint" type="planar">
    <parent link="odom"/>
    <child link="base_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
  </joint>
  <link name="base_link">
    <inertial>
      <origin xyz="0.011111111111111112 0.0 0.2361111111111111" rpy="0.0 0.0 0.0"/>
      <mass value="45.0"/>
      <inertia ixx="2.5968749999999994" ixy="0.0" ixz="0.0" iyy="2.9718750000000003" iyz="0.0" izz="1.8937500000000005"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.2" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.55 0.45 0.3"/></geometry>
      <material name="body"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.2" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.55 0.45 0.3"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.1 0.0 0.5249999999999999" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.14 0.14 0.3499999999999999"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0.1 0.0 0.5249999999999999" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.14 0.14 0.3499999999999999"/></geometry>
    </collision>
  </link>
  <link name="left_wheel_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0017333333333333333" ixy="0.0" ixz="0.0" iyy="0.0017333333333333333" iyz="0.0" izz="0.0032"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
      <geometry><cylinder radius="0.08" length="0.04"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
      <geometry><cylinder radius="0.08" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel_link"/>
    <origin xyz="0.0 0.2 0.08" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="20.0" velocity="20.0"/>
  </joint>
  <link name="right_wheel_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0017333333333333333" ixy="0.0" ixz="0.0" iyy="0.0017333333333333333" iyz="0.0" izz="0.0032"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
      <geometry><cylinder radius="0.08" length="0.04"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
      <geometry><cylinder radius="0.08" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel_link"/>
    <origin xyz="0.0 -0.2 0.08" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="20.0" velocity="20.0"/>
  </joint>
  <link name="caster_front_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.1"/>
      <inertia ixx="4e-05" ixy="0.0" ixz="0.0" iyy="4e-05" iyz="0.0" izz="4e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
  <joint name="caster_front_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_front_link"/>
    <origin xyz="0.22 0.0 0.03" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="caster_rear_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.1"/>
      <inertia ixx="4e-05" ixy="0.0" ixz="0.0" iyy="4e-05" iyz="0.0" izz="4e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
  <joint name="caster_rear_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_rear_link"/>
    <origin xyz="-0.22 0.0 0.03" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="laser_front_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-07" ixy="0.0" ixz="0.0" iyy="1e-07" iyz="0.0" izz="1e-07"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.03" length="0.04"/></geometry>
      <material name="sensor"/>
    </visual>
  </link>
  <joint name="laser_front_joint" type="fixed">
    <parent link="base_link"/>
    <child link="laser_front_link"/>
    <origin xyz="0.275 0.225 0.2" rpy="0.0 0.0 0.7853981633974483"/>
  </joint>
  <link name="laser_rear_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-07" ixy="0.0" ixz="0.0" iyy="1e-07" iyz="0.0" izz="1e-07"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.03" length="0.04"/></geometry>
      <material name="sensor"/>
    </visual>
  </link>
  <joint name="laser_rear_joint" type="fixed">
    <parent link="base_link"/>
    <child link="laser_rear_link"/>
    <origin xyz="-0.275 -0.225 0.2" rpy="0.0 0.0 -2.356194490192345"/>
  </joint>
  <link name="arm_base_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-07" ixy="0.0" ixz="0.0" iyy="1e-07" iyz="0.0" izz="1e-07"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.05" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.06" length="0.1"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.05" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.06" length="0.1"/></geometry>
    </collision>
  </link>
  <joint name="arm_mount_joint" type="fixed">
    <parent link="base_link"/>
    <child link="arm_base_link"/>
    <origin xyz="0.1 0.0 0.7" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="arm_link_1">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="2.5"/>
      <inertia ixx="0.0075" ixy="0.0" ixz="0.0" iyy="0.0075" iyz="0.0" izz="0.0075"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.06" length="0.144"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.06" length="0.144"/></geometry>
    </collision>
  </link>
  <joint name="arm_joint_1" type="revolute">
    <parent link="arm_base_link"/>
    <child link="arm_link_1"/>
    <origin xyz="0.0 0.0 0.1" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="2.0"/>
  </joint>
  <link name="arm_link_2">
    <inertial>
      <origin xyz="0.2125 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="3.0"/>
      <inertia ixx="0.07265625" ixy="0.0" ixz="0.0" iyy="0.07265625" iyz="0.0" izz="0.07265625"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.05" length="0.12"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.05" length="0.12"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.2125 0.0 0.0" rpy="0.0 1.5707963267948966 0.0"/>
      <geometry><cylinder radius="0.04000000000000001" length="0.425"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0.2125 0.0 0.0" rpy="0.0 1.5707963267948966 0.0"/>
      <geometry><cylinder radius="0.04000000000000001" length="0.425"/></geometry>
    </collision>
  </link>
  <joint name="arm_joint_2" type="revolute">
    <parent link="arm_link_1"/>
    <child link="arm_link_2"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-2.0" upper="2.8" effort="150.0" velocity="2.0"/>
  </joint>
  <link name="arm_link_3">
    <inertial>
      <origin xyz="0.196 0.0 0.055" rpy="0.0 0.0 0.0"/>
      <mass value="2.0"/>
      <inertia ixx="0.043216570927223516" ixy="0.0" ixz="0.0" iyy="0.043216570927223516" iyz="0.0" izz="0.043216570927223516"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.045" length="0.108"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.045" length="0.108"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.196 0.0 0.0" rpy="0.0 1.5707963267948966 0.0"/>
      <geometry><cylinder radius="0.036" length="0.392"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0.196 0.0 0.0" rpy="0.0 1.5707963267948966 0.0"/>
      <geometry><cylinder radius="0.036" length="0.392"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.392 0.0 0.055" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.036" length="0.11"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0.392 0.0 0.055" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.036" length="0.11"/></geometry>
    </collision>
  </link>
  <joint name="arm_joint_3" type="revolute">
    <parent link="arm_link_2"/>
    <child link="arm_link_3"/>
    <origin xyz="0.425 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-2.8" upper="2.8" effort="100.0" velocity="2.5"/>
  </joint>
  <link name="arm_link_4">
    <inertial>
      <origin xyz="0.0 -0.05 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.9"/>
      <inertia ixx="0.0031499999999999996" ixy="0.0" ixz="0.0" iyy="0.0031499999999999996" iyz="0.0" izz="0.0031499999999999996"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.04" length="0.096"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.04" length="0.096"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.0 -0.05 0.0" rpy="1.5707963267948966 0.0 0.0"/>
      <geometry><cylinder radius="0.032" length="0.1"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0.0 -0.05 0.0" rpy="1.5707963267948966 0.0 0.0"/>
      <geometry><cylinder radius="0.032" length="0.1"/></geometry>
    </collision>
  </link>
  <joint name="arm_joint_4" type="revolute">
    <parent link="arm_link_3"/>
    <child link="arm_link_4"/>
    <origin xyz="0.392 0.0 0.11" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.0"/>
  </joint>
  <link name="arm_link_5">
    <inertial>
      <origin xyz="0.0 0.045 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.9"/>
      <inertia ixx="0.0028875" ixy="0.0" ixz="0.0" iyy="0.0028875" iyz="0.0" izz="0.0028875"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.04" length="0.096"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.04" length="0.096"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.0 0.045 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
      <geometry><cylinder radius="0.032" length="0.09"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.045 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
      <geometry><cylinder radius="0.032" length="0.09"/></geometry>
    </collision>
  </link>
  <joint name="arm_joint_5" type="revolute">
    <parent link="arm_link_4"/>
    <child link="arm_link_5"/>
    <origin xyz="0.0 -0.1 0.0" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.0"/>
  </joint>
  <link name="arm_link_6">
    <inertial>
      <origin xyz="0.0 0.0 0.035" rpy="0.0 0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0033333333333333335" ixy="0.0" ixz="0.0" iyy="0.0029666666666666674" iyz="0.0" izz="0.0020333333333333336"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.035" length="0.084"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.035" length="0.084"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.0 0.0 0.035" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.06 0.12 0.07"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.035" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.06 0.12 0.07"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.065 0.0 0.05500000000000001" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.025 0.08 0.03"/></geometry>
      <material name="sensor"/>
    </visual>
    <collision>
      <origin xyz="-0.065 0.0 0.05500000000000001" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.025 0.08 0.03"/></geometry>
    </collision>
  </link>
  <joint name="arm_joint_6" type="revolute">
    <parent link="arm_link_5"/>
    <child link="arm_link_6"/>
    <origin xyz="0.0 0.09 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.0"/>
  </joint>
  <link name="finger_left_link">
    <inertial>
      <origin xyz="0.0 0.005 0.03" rpy="0.0 0.0 0.0"/>
      <mass value="0.05"/>
      <inertia ixx="1.5416666666666668e-05" ixy="0.0" ixz="0.0" iyy="1.6666666666666667e-05" iyz="0.0" izz="2.0833333333333334e-06"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.005 0.03" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.02 0.01 0.06"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0.0 0.005 0.03" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.02 0.01 0.06"/></geometry>
    </collision>
  </link>
  <joint name="finger_left_joint" type="prismatic">
    <parent link="arm_link_6"/>
    <child link="finger_left_link"/>
    <origin xyz="0.0 0.0 0.07" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="0.0" upper="0.05" effort="40.0" velocity="0.1"/>
  </joint>
  <link name="finger_right_link">
    <inertial>
      <origin xyz="0.0 -0.005 0.03" rpy="0.0 0.0 0.0"/>
      <mass value="0.05"/>
      <inertia ixx="1.5416666666666668e-05" ixy="0.0" ixz="0.0" iyy="1.6666666666666667e-05" iyz="0.0" izz="2.0833333333333334e-06"/>
    </inertial>
    <visual>
      <origin xyz="0.0 -0.005 0.03" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.02 0.01 0.06"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0.0 -0.005 0.03" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.02 0.01 0.06"/></geometry>
    </collision>
  </link>
  <joint name="finger_right_joint" type="prismatic">
    <parent link="arm_link_6"/>
    <child link="finger_right_link"/>
    <origin xyz="0.0 0.0 0.07" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="0.0" upper="0.05" effort="40.0" velocity="0.1"/>
  </joint>
  <link name="ee_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-07" ixy="0.0" ixz="0.0" iyy="1e-07" iyz="0.0" izz="1e-07"/>
    </inertial>
  </link>
  <joint name="ee_joint" type="fixed">
    <parent link="arm_link_6"/>
    <child link="ee_link"/>
    <origin xyz="0.0 0.0 0.11" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="camera_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-07" ixy="0.0" ixz="0.0" iyy="1e-07" iyz="0.0" izz="1e-07"/>
    </inertial>
  </link>
  <joint name="camera_joint" type="fixed">
    <parent link="arm_link_6"/>
    <child link="camera_link"/>
    <origin xyz="-0.065 0.0 0.07" rpy="0.0 -1.5707963267948966 0.0"/>
  </joint>
  <link name="camera_optical_frame">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-07" ixy="0.0" ixz="0.0" iyy="1e-07" iyz="0.0" izz="1e-07"/>
    </inertial>
  </link>
  <joint name="camera_optical_joint" type="fixed">
    <parent link="camera_link"/>
    <child link="camera_optical_frame"/>
    <origin xyz="0.0 0.0 0.0" rpy="-1.5707963267948966 0.0 -1.5707963267948966"/>
  </joint>
</robot>
