cmake_minimum_required(VERSION 3.16)
project(planar_quad_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

# The PyPI ROS 2 wheels export *__rosidl_generator_py targets whose
# INTERFACE_INCLUDE_DIRECTORIES name paths of the machine the wheels were built
# on (/opt/python/...), and CMake refuses imported targets with non-existent
# include directories. Drop such entries; on a real ROS 2 install every path
# exists and this loop changes nothing.
foreach(_dep std_msgs builtin_interfaces)
  set(_tgt "${_dep}::${_dep}__rosidl_generator_py")
  if(TARGET ${_tgt})
    get_target_property(_dirs ${_tgt} INTERFACE_INCLUDE_DIRECTORIES)
    if(_dirs)
      set(_kept "")
      foreach(_d IN LISTS _dirs)
        if(EXISTS "${_d}" OR _d MATCHES "^\\$<")
          list(APPEND _kept "${_d}")
        endif()
      endforeach()
      set_target_properties(${_tgt} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
    endif()
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/PlanarQuadState.msg"
  "msg/RotorCommand.msg"
  "msg/EpisodeInfo.msg"
  "msg/SuppressorStatus.msg"
  "msg/FleetState.msg"
  "msg/FleetCommand.msg"
  "msg/Observation.msg"
  "msg/ActionCommand.msg"
  "msg/FleetObservation.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
