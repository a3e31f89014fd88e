# The paper's label-uncertainty heuristic: aggregate each track's points into one label, take the
# convex hull, IoU with the label rectangle, and map IoU to a Laplace scale.
add_library(lasernet_label_uncertainty STATIC src/label_uncertainty.cpp)
target_include_directories(lasernet_label_uncertainty PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(lasernet_label_uncertainty PUBLIC lasernet_detector)
