<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ebrake_bringup</name>
  <version>0.1.0</version>
  <description>Launch files of the ebrake graph: simulator, estimator and controller in lockstep with the packages' parameter files.</description>
  <maintainer email="ebrake@example.org">ebrake developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ebrake_sim</exec_depend>
  <exec_depend>ebrake_estimator</exec_depend>
  <exec_depend>ebrake_controller</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
