<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>msbs_core</name>
  <version>0.1.0</version>
  <description>Pure-Python physics and control core of the MSBS simulator (no ROS imports): coil fields,
    magnet forces, equilibrium, linearisation, geometry identification, 6-DOF closed-loop simulation.</description>
  <maintainer email="msbs-sim@example.org">MSBS simulator developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
