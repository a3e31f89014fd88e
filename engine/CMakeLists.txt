# The network executor: builds the graph from a weight file, rewrites it (fold, fuse, concat in
# place), plans one activation arena and runs the kernels. Knows nothing of LiDAR.
add_library(lasernet_engine STATIC
  src/graph.cpp
  src/graph_builder.cpp
  src/passes.cpp
  src/memory_planner.cpp
  src/network.cpp
  src/calibration.cpp
)
target_include_directories(lasernet_engine PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(lasernet_engine PUBLIC lasernet_kernels lasernet_model_io)
