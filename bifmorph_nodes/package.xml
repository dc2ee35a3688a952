<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bifmorph_nodes</name>
  <version>0.1.0</version>
  <description>
    Nodes of bifmorph: a simulated panel (plant), a sampled feedback controller,
    a sweep scheduler that pushes the closed loop across its Hopf bifurcation,
    a damage detector working on the measured stability boundary, and a
    recorder, monitor and replay. The numerical core (bifmorph_nodes.core)
    does not depend on ROS.
  </description>
  <maintainer email="bifmorph@example.com">bifmorph developers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS packages; launch, launch_ros, ament_index_python: launch/bifmorph.launch.py -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>bifmorph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- third-party Python, by rosdep key (ros/rosdistro rosdep/python.yaml) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-psutil</exec_depend>
  <!-- the bag reader's ros2msg decoder; rosdistro's pip key for mcap_ros2 -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- no rosdistro key yet: the pip form of a key (python3-<pip name>-pip) -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-rerun-sdk-pip</exec_depend>
  <!-- bifmorph campaign: the Debian package names (rosdep keys not verified here);
       pip: dask, distributed, tqdm, threadpoolctl, pinned in requirements.txt -->
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
