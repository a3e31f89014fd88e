# Compute kernels: fp32, NCHW, no knowledge of graphs or files. Per-ISA sources are compiled with
# their ISA's flags; everything else with the x86-64 baseline.
add_library(lasernet_kernels STATIC
  src/isa.cpp
  src/gemm.cpp
  src/gemm_scalar.cpp
  src/gemm_avx2.cpp
  src/gemm_avx512.cpp
  src/conv2d.cpp
  src/conv_transpose2d.cpp
  src/batch_norm.cpp
  src/elementwise.cpp
  src/reference/gemm_reference.cpp
  src/reference/conv_reference.cpp
)
set_source_files_properties(src/gemm_avx2.cpp PROPERTIES COMPILE_OPTIONS "${LASERNET_AVX2_FLAGS}")
set_source_files_properties(src/gemm_avx512.cpp PROPERTIES COMPILE_OPTIONS "${LASERNET_AVX512_FLAGS}")
target_include_directories(lasernet_kernels PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(lasernet_kernels PUBLIC OpenMP::OpenMP_CXX PRIVATE lasernet_xsimd)
