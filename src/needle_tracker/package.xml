<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>needle_tracker</name>
  <version>0.1.0</version>
  <description>Needle tip sensing: position sensor models and Kalman filtering (filterpy) for bevel-tip needle steering.</description>
  <maintainer email="maintainers@needle-steering.invalid">needle-steering maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-filterpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>needle_plant</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
