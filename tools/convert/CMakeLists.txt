# lasernet-convert: PyTorch checkpoints to .lnw without Python. The pickle is run by a restricted
# reader of our own (no code from the file is ever executed).
add_library(lasernet_convert STATIC
  src/zip_archive.cpp
  src/pickle_reader.cpp
  src/tensor_decode.cpp
  src/utf8.cpp
  src/checkpoint.cpp
  src/converter.cpp
  $<IF:$<BOOL:${LASERNET_HAVE_ONNX}>,src/onnx_import.cpp,src/onnx_unavailable.cpp>
)
if(LASERNET_HAVE_ONNX)
  target_link_libraries(lasernet_convert PRIVATE onnx_proto)
endif()
target_include_directories(lasernet_convert PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
# The detector only to validate the configuration's detector sections at conversion time.
target_link_libraries(lasernet_convert PUBLIC lasernet_model_io PRIVATE lasernet_detector nlohmann_json::nlohmann_json)

add_executable(lasernet-convert lasernet_convert_main.cpp)
target_link_libraries(lasernet-convert PRIVATE lasernet_convert)
