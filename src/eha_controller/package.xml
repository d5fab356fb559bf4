<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eha_controller</name>
  <version>0.1.0</version>
  <description>Position loop (NTSMC, eq. 11/15, Remark 3), actor-critic force loop (eq. 31-34) and the DBC/BSMCDO baselines, as a numpy core and rclpy nodes.</description>
  <maintainer email="eha-ftc@example.com">EHA FTC maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>eha_common</exec_depend>
  <exec_depend>eha_observers</exec_depend>
  <exec_depend>eha_plant</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
