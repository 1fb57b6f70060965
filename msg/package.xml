<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>centroidal_msgs</name>
  <version>0.1.0</version>
  <description>
    Messages of the centroidal motion planner (Garcia, Griffin, Pratt: convex optimization
    of the full centroidal dynamics): the contact plan and measured centroidal state it
    takes, and the centroidal trajectories (CoM, angular momentum, contact wrenches) it
    publishes.
  </description>
  <maintainer email="maintainers@centroidal.invalid">centroidal maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>
  <depend>std_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
