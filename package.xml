<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>primary_controller</name>
  <version>0.1.0</version>
  <description>
    Primary-controller torques of a serial industrial robot arm: inverse geometry of a straight-line
    end-effector motion with the quintic law, the Lagrangian dynamic model
    A(q)q'' + B(q)P + C(q)R + G(q) = Q (Badoiu), streamed as joint efforts at a fixed rate,
    with an MCAP recorder, an offline comparison with the paper's closed forms and a MuJoCo plant
    that the torque stream drives.
  </description>
  <maintainer email="primary-controller@users.noreply.github.com">primary_controller maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every key below is a rosdep key of ros/rosdistro (rosdep/base.yaml, rosdep/python.yaml)
       or a ROS package of the jazzy distribution (test/test_package_xml.py checks it against
       the copies in test/data/rosdistro/). The dependencies that have no rosdep key (the PyPI
       packages mcap, zstandard, lz4 and example-robot-data) are in requirements-pip-only.txt,
       which requirements.txt includes. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>
  <exec_depend>xacro</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <!-- launch/view.launch.py -->
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rviz2</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>python3-flake8-quotes</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>pinocchio</test_depend>
  <test_depend>mcap-ros2-support</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>
  <test_depend>python3-rosdep</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
