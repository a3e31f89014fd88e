# Evaluation: bird's-eye-view average precision, calibration of the predicted Laplace
# distributions, and SVG plots of both.
add_library(lasernet_evaluation STATIC
  src/average_precision.cpp
  src/calibration.cpp
  src/svg_plot.cpp
)
target_include_directories(lasernet_evaluation PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(lasernet_evaluation PUBLIC lasernet_detector)
