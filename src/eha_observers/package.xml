<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eha_observers</name>
  <version>0.1.0</version>
  <description>Nonlinear disturbance observers of Phan and Ahn 2022: mismatched (eq. 13) and matched (eq. 20), as a numpy core and rclpy nodes.</description>
  <maintainer email="eha-ftc@example.com">EHA FTC maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>eha_common</exec_depend>
  <exec_depend>eha_plant</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
