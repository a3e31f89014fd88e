# File formats: the model configuration, the network it implies, the .lnw weight file and .npy
# arrays. Used by the engine and the tools; knows nothing of kernels.
add_library(lasernet_model_io STATIC
  src/crc32.cpp
  src/model_config.cpp
  src/network_spec.cpp
  src/graph_spec.cpp
  src/weight_file.cpp
  src/npy.cpp
  src/file_bytes.cpp
  src/atomic_file.cpp
  src/config_keys.cpp
)
target_include_directories(lasernet_model_io PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(lasernet_model_io PRIVATE nlohmann_json::nlohmann_json)
