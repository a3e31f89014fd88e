add_library(lasernet_sim STATIC scene.cpp lidar.cpp)
target_include_directories(lasernet_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(lasernet_sim PUBLIC lasernet_detector)

add_executable(lasernet-sim lasernet_sim_main.cpp)
target_link_libraries(lasernet-sim PRIVATE lasernet_sim nlohmann_json::nlohmann_json)
