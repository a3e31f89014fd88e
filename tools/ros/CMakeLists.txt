# The ROS 1 node, lasernet_ros_node, and the messages it publishes (msg/), generated with Debian's
# gencpp and genpy into the build tree. The messages' C++ and the PointCloud2 and detection conversions are
# a library (lasernet_ros) that lasernet-detect's bag input links too.
set(LASERNET_ROS_GENERATED ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(LASERNET_ROS_INCLUDE_PATHS -I lasernet_ros:${CMAKE_CURRENT_SOURCE_DIR}/msg -I std_msgs:/usr/share/std_msgs/msg
                               -I geometry_msgs:/usr/share/geometry_msgs/msg)
set(LASERNET_ROS_MESSAGE_HEADERS "")
foreach(message IN ITEMS Object ObjectArray)
  set(header ${LASERNET_ROS_GENERATED}/lasernet_ros/${message}.h)
  add_custom_command(
    OUTPUT ${header}
    COMMAND /usr/bin/python3 ${LASERNET_GENCPP} ${CMAKE_CURRENT_SOURCE_DIR}/msg/${message}.msg -p lasernet_ros
            -o ${LASERNET_ROS_GENERATED}/lasernet_ros -e /usr/share/gencpp
            ${LASERNET_ROS_INCLUDE_PATHS}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/msg/${message}.msg ${CMAKE_CURRENT_SOURCE_DIR}/msg/Object.msg
    COMMENT "gencpp: lasernet_ros/${message}")
  list(APPEND LASERNET_ROS_MESSAGE_HEADERS ${header})
endforeach()
# The same messages for Python (genpy), so that rostopic echo, rospy and rosbag's Python API read
# them with PYTHONPATH=build/tools/ros/python.
set(LASERNET_ROS_PYTHON ${CMAKE_CURRENT_BINARY_DIR}/python/lasernet_ros)
set(LASERNET_ROS_MESSAGE_MODULES ${LASERNET_ROS_PYTHON}/__init__.py ${LASERNET_ROS_PYTHON}/msg/__init__.py)
foreach(message IN ITEMS Object ObjectArray)
  list(APPEND LASERNET_ROS_MESSAGE_MODULES ${LASERNET_ROS_PYTHON}/msg/_${message}.py)
endforeach()
add_custom_command(
  OUTPUT ${LASERNET_ROS_MESSAGE_MODULES}
  COMMAND /usr/bin/python3 ${LASERNET_GENPY} ${CMAKE_CURRENT_SOURCE_DIR}/msg/Object.msg -p lasernet_ros
          -o ${LASERNET_ROS_PYTHON}/msg ${LASERNET_ROS_INCLUDE_PATHS}
  COMMAND /usr/bin/python3 ${LASERNET_GENPY} ${CMAKE_CURRENT_SOURCE_DIR}/msg/ObjectArray.msg -p lasernet_ros
          -o ${LASERNET_ROS_PYTHON}/msg ${LASERNET_ROS_INCLUDE_PATHS}
  COMMAND /usr/bin/python3 ${LASERNET_GENPY} --initpy -p lasernet_ros -o ${LASERNET_ROS_PYTHON}/msg
  COMMAND ${CMAKE_COMMAND} -E touch ${LASERNET_ROS_PYTHON}/__init__.py
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/msg/Object.msg ${CMAKE_CURRENT_SOURCE_DIR}/msg/ObjectArray.msg
  COMMENT "genpy: lasernet_ros/Object, lasernet_ros/ObjectArray")
add_custom_target(lasernet_ros_messages ALL DEPENDS ${LASERNET_ROS_MESSAGE_HEADERS} ${LASERNET_ROS_MESSAGE_MODULES})

add_library(lasernet_ros STATIC ros_messages.cpp)
add_dependencies(lasernet_ros lasernet_ros_messages)
target_include_directories(lasernet_ros PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${LASERNET_ROS_GENERATED})
target_link_libraries(lasernet_ros PUBLIC lasernet_detector PkgConfig::LASERNET_ROSCPP)

add_executable(lasernet_ros_node lasernet_ros_node.cpp)
target_link_libraries(lasernet_ros_node PRIVATE lasernet_ros)
install(TARGETS lasernet_ros_node RUNTIME DESTINATION bin)
install(FILES msg/Object.msg msg/ObjectArray.msg DESTINATION share/lasernet_ros/msg)
install(FILES lasernet.rviz DESTINATION share/lasernet_ros)
install(DIRECTORY ${LASERNET_ROS_PYTHON} DESTINATION lib/python3/dist-packages)
