# aerial_cap_interfaces: the service and action types of aerial_cap_planner (rosidl).
# CMake >= 3.21 for the IMPORTED_TARGETS directory property used below.
cmake_minimum_required(VERSION 3.21)
project(aerial_cap_interfaces C CXX)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(action_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(shape_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ErrorCode.msg"
  "msg/PlanningStatistics.msg"
  "msg/CollisionObject.msg"
  "msg/Scene.msg"
  "srv/ApplyScene.srv"
  "srv/GetScene.srv"
  "srv/PlanTaskTrajectory.srv"
  "action/ExecuteTaskTrajectory.action"
  "action/PlanAndExecute.action"
  "action/ExecuteMission.action"
  DEPENDENCIES builtin_interfaces geometry_msgs nav_msgs trajectory_msgs action_msgs std_msgs shape_msgs
)

# ROS 2 Jazzy from PyPI wheels: the wheels were built in manylinux, and their exported
# *__rosidl_generator_py targets name /opt/python/cp3XX-cp3XX/... include directories (Python and NumPy
# headers) that do not exist here ("Imported target ... includes non-existent path"). Replace them by this
# machine's Python and NumPy include directories. On a real Jazzy install no target names /opt/python/ and
# nothing changes.
get_directory_property(_imported_targets IMPORTED_TARGETS)
set(_python_found FALSE)
foreach(_target IN LISTS _imported_targets)
  get_target_property(_includes ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _includes)
    continue()
  endif()
  set(_kept "")
  set(_dropped FALSE)
  foreach(_dir IN LISTS _includes)
    if(_dir MATCHES "^/opt/python/" AND NOT EXISTS "${_dir}")
      set(_dropped TRUE)
    else()
      list(APPEND _kept "${_dir}")
    endif()
  endforeach()
  if(_dropped)
    if(NOT _python_found)
      find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
      set(_python_found TRUE)
    endif()
    list(APPEND _kept ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
    list(REMOVE_DUPLICATES _kept)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
    message(STATUS "${_target}: /opt/python/ include directories replaced by ${Python3_INCLUDE_DIRS}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
