cmake_minimum_required(VERSION 3.8)
project(l2f_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/LookAhead.msg"
  "msg/MissionPlan.msg"
  "msg/SeparationFace.msg"
  "msg/ResolutionProposal.msg"
  "msg/ResolutionOutcome.msg"
  "msg/FullStateSetpoint.msg"
  "msg/Event.msg"
  "srv/ResolveConflict.srv"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

# The ROS 2 wheels on PyPI were built in a manylinux container; their exported CMake targets
# list include directories that exist only there, and CMake's generate step rejects them.
# Keep existing paths and generator expressions, drop the rest. A no-op on native installs.
get_property(_l2f_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_l2f_target IN LISTS _l2f_imported)
  get_target_property(_l2f_dirs ${_l2f_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_l2f_dirs)
    set(_l2f_kept "")
    foreach(_l2f_dir IN LISTS _l2f_dirs)
      if(_l2f_dir MATCHES "^\\$<" OR EXISTS "${_l2f_dir}")
        list(APPEND _l2f_kept "${_l2f_dir}")
      endif()
    endforeach()
    set_target_properties(${_l2f_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_l2f_kept}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
