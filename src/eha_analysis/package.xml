<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eha_analysis</name>
  <version>0.1.0</version>
  <description>Offline analysis of recorded EHA runs: rosbag2/MCAP bag I/O, scoring (paper Tables 2-3), figures and reports; imports no ROS Python package.</description>
  <maintainer email="eha-ftc@example.com">EHA FTC maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>eha_common</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
