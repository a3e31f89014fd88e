add_library(lasernet_kitti_labels STATIC kitti_labels.cpp)
target_include_directories(lasernet_kitti_labels PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(lasernet_kitti_labels PUBLIC lasernet_detector)
add_library(lasernet_folder_run STATIC folder_run.cpp)
target_include_directories(lasernet_folder_run PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(lasernet_folder_run PRIVATE lasernet_model_io nlohmann_json::nlohmann_json)
add_executable(lasernet-detect lasernet_detect_main.cpp)
target_link_libraries(lasernet-detect PRIVATE lasernet_kitti_labels lasernet_folder_run lasernet_detector
                                              nlohmann_json::nlohmann_json Threads::Threads)
# With ROS, --input DRIVE.bag --topic T reads a bag (bag_input.cpp, librosbag).
if(LASERNET_HAVE_ROS)
  add_library(lasernet_bag_input STATIC bag_input.cpp)
  target_include_directories(lasernet_bag_input PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(lasernet_bag_input PUBLIC lasernet_ros PRIVATE ${LASERNET_ROSBAG_LIBRARY}
                                                                    ${LASERNET_ROSBAG_STORAGE_LIBRARY})
  target_include_directories(lasernet_bag_input SYSTEM PRIVATE ${LASERNET_ROSBAG_INCLUDE_DIRS})
  target_link_libraries(lasernet-detect PRIVATE lasernet_bag_input)
  target_compile_definitions(lasernet-detect PRIVATE LASERNET_WITH_BAGS)
endif()
