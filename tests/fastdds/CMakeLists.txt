# The Fast DDS peer of the node's tests and benches (see peer.cpp). Built by
# scripts/fastdds-peer.sh into target/fastdds-peer/.
#
#   msg/*.msg + interfaces/**  --ros_idl.py (rosidl)-->  ros_types.idl
#   ros_types.idl              --fastddsgen-->           ros_types{,PubSubTypes}.{h,cxx}
cmake_minimum_required(VERSION 3.16)
project(centroidal_fastdds_peer CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(fastcdr REQUIRED)
find_package(fastrtps REQUIRED)
find_program(FASTDDSGEN fastddsgen REQUIRED)
# Debian's rosidl lives in the system interpreter's dist-packages.
find_program(SYSTEM_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)

get_filename_component(REPO "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
file(GLOB MSG_FILES "${REPO}/msg/*.msg")
file(GLOB_RECURSE DEP_FILES "${CMAKE_CURRENT_SOURCE_DIR}/interfaces/*")

set(GEN "${CMAKE_CURRENT_BINARY_DIR}/gen")
add_custom_command(
  OUTPUT "${GEN}/ros_types.idl"
  COMMAND ${CMAKE_COMMAND} -E make_directory "${GEN}"
  COMMAND ${SYSTEM_PYTHON} "${CMAKE_CURRENT_SOURCE_DIR}/ros_idl.py" "${REPO}" "${GEN}/ros_types.idl" > /dev/null
  DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/ros_idl.py" ${MSG_FILES} ${DEP_FILES}
  COMMENT "rosidl: msg/ -> ros_types.idl (rmw_fastrtps names)")
add_custom_command(
  OUTPUT "${GEN}/ros_types.cxx" "${GEN}/ros_types.h" "${GEN}/ros_typesPubSubTypes.cxx" "${GEN}/ros_typesPubSubTypes.h"
  COMMAND ${FASTDDSGEN} -replace -d "${GEN}" "${GEN}/ros_types.idl" > /dev/null
  DEPENDS "${GEN}/ros_types.idl"
  COMMENT "fastddsgen: ros_types.idl -> C++ types")

add_executable(centroidal_fastdds_peer
  peer.cpp "${GEN}/ros_types.cxx" "${GEN}/ros_typesPubSubTypes.cxx")
target_include_directories(centroidal_fastdds_peer PRIVATE "${GEN}")
target_link_libraries(centroidal_fastdds_peer fastrtps fastcdr)
