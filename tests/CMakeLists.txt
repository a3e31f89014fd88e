include(GoogleTest)

add_executable(lasernet_kernel_tests
  kernels/gemm_test.cpp
  kernels/isa_test.cpp
  kernels/conv_test.cpp
  kernels/batch_norm_test.cpp
)
target_link_libraries(lasernet_kernel_tests PRIVATE lasernet_kernels GTest::gtest_main)
gtest_discover_tests(lasernet_kernel_tests DISCOVERY_TIMEOUT 60)

add_executable(lasernet_model_io_tests
  model_io/crc32_test.cpp
  model_io/model_config_test.cpp
  model_io/weight_file_test.cpp
  model_io/npy_test.cpp
)
target_link_libraries(lasernet_model_io_tests PRIVATE lasernet_model_io nlohmann_json::nlohmann_json GTest::gmock GTest::gtest_main)
target_compile_definitions(lasernet_model_io_tests PRIVATE LASERNET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(lasernet_model_io_tests DISCOVERY_TIMEOUT 60)
