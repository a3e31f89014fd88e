include(GoogleTest)

add_executable(lasernet_kernel_tests
  kernels/gemm_test.cpp
  kernels/isa_test.cpp
  kernels/conv_test.cpp
  kernels/batch_norm_test.cpp
)
target_link_libraries(lasernet_kernel_tests PRIVATE lasernet_kernels GTest::gtest_main)
gtest_discover_tests(lasernet_kernel_tests DISCOVERY_TIMEOUT 60)
