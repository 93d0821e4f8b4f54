<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>piezo_force_control</name>
  <version>0.1.0</version>
  <description>
    Robust external force control with an acceleration-free disturbance observer for
    piezoelectric micro-positioners (generalized Prandtl-Ishlinskii hysteresis compensation),
    with a plant simulator, a proportional-integral baseline and rosbag2 evaluation.
  </description>
  <maintainer email="maintainers@piezo-force-control.invalid">piezo_force_control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- rosbag2 files without rosbag2_py (evaluation, recorder) -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- PI GCS controllers over TCP (the hardware bridge) -->
  <exec_depend>python3-pipython-pip</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- Without a rosdep key, installed by the README's set-up (requirements.txt, pinned):
       mcap (reading MCAP bags in piezo_force_control/evaluation/bag_files.py) and
       dask + distributed (robustness studies on a cluster, optional at run time). -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <!-- the independent reader the recorder's bags are checked with (test_recorder.py) -->
  <test_depend>mcap-ros2-support</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
