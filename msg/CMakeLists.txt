cmake_minimum_required(VERSION 3.8)
project(centroidal_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)

# The .msg files sit directly in this package's folder (the repository's msg/, as
# docs/messages.md says), not in the conventional msg/msg/. rosidl takes the kind of an
# interface from the name of its file's parent folder ("msg", "srv", "action"): it
# installs Contact.msg to share/centroidal_msgs/<parent>/ and registers
# "<parent>/Contact.msg" in the ament index, where `ros2 interface` and rosidl_runtime_py
# look for "msg/". Passing "${CMAKE_CURRENT_SOURCE_DIR}/..:msg/Contact.msg" would work
# only while this folder is named msg, and break when the package is copied or linked
# into a workspace as src/centroidal_msgs. So the files are copied into
# <build>/interfaces/msg/ and given to rosidl as "<base>:<relative path>" tuples (the
# form rosidl_generate_interfaces accepts for files outside the source folder);
# configure_file re-runs CMake when a .msg file changes.
set(msg_files
  Contact.msg
  ContactPhase.msg
  ContactPlan.msg
  CentroidalState.msg
  CentroidalKnot.msg
  CentroidalTrajectory.msg
)
set(interface_base "${CMAKE_CURRENT_BINARY_DIR}/interfaces")
set(interface_tuples "")
foreach(msg_file ${msg_files})
  configure_file("${msg_file}" "${interface_base}/msg/${msg_file}" COPYONLY)
  list(APPEND interface_tuples "${interface_base}:msg/${msg_file}")
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  ${interface_tuples}
  DEPENDENCIES builtin_interfaces geometry_msgs std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
