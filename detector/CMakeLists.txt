# From a sweep to objects: range-image projection, the network (through the engine), decoding,
# mean-shift clustering, variance-weighted fusion and adaptive NMS.
add_library(lasernet_detector STATIC
  src/box.cpp
  src/polygon.cpp
  src/detector_config.cpp
  src/range_image.cpp
  src/head_decoder.cpp
  src/mean_shift.cpp
  src/postprocess.cpp
  src/motion_direction.cpp
  src/detector.cpp
  src/point_cloud_io.cpp
  src/point_fields.cpp
  src/lzf.cpp
  c_api/c_api.cpp
)
configure_file(c_api/version.h.in ${PROJECT_BINARY_DIR}/generated/lasernet/version.h @ONLY)
target_include_directories(lasernet_detector PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/c_api/include>
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(lasernet_detector PUBLIC lasernet_engine PRIVATE nlohmann_json::nlohmann_json)

add_subdirectory(training)
add_subdirectory(label_uncertainty)
add_subdirectory(evaluation)
