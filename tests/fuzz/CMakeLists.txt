# libFuzzer targets (clang only): configure with -DLASERNET_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++,
# then tools/scripts/run-fuzzers.sh runs each over its committed seed corpus for a bounded time.
set(LASERNET_FUZZ_TARGETS weight_file torch_checkpoint pickle safetensors npy pcd kitti_bin c_api_points config npy_shapes)
if(LASERNET_HAVE_ONNX)
  list(APPEND LASERNET_FUZZ_TARGETS onnx)
endif()
foreach(target IN LISTS LASERNET_FUZZ_TARGETS)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_${target} PRIVATE lasernet_convert lasernet_detector)
endforeach()
