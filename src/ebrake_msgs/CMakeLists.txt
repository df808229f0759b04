cmake_minimum_required(VERSION 3.8)
project(ebrake_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

# The PyPI ROS wheels export include folders of the machine that built them; drop the ones that do not exist here.
foreach(dep std_msgs builtin_interfaces)
  if(TARGET ${dep}::${dep}__rosidl_generator_py)
    get_target_property(dirs ${dep}::${dep}__rosidl_generator_py INTERFACE_INCLUDE_DIRECTORIES)
    set(existing "")
    foreach(dir IN LISTS dirs)
      if(EXISTS "${dir}")
        list(APPEND existing "${dir}")
      endif()
    endforeach()
    set_target_properties(${dep}::${dep}__rosidl_generator_py PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${existing}")
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/BrakeCommand.msg"
  "msg/FrictionEstimate.msg"
  "msg/GroundSpeed.msg"
  "msg/GroundTruth.msg"
  "msg/SimStatus.msg"
  "msg/WheelStates.msg"
  DEPENDENCIES std_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
