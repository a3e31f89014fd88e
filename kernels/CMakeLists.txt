# Compute kernels: fp32, bf16 and int8, NCHW and NHWC, no knowledge of graphs or files. Per-ISA sources are compiled with
# their ISA's flags; everything else with the x86-64 baseline.
add_library(lasernet_kernels STATIC
  src/isa.cpp
  src/gemm.cpp
  src/gemm_scalar.cpp
  src/conv2d.cpp
  src/conv_transpose2d.cpp
  src/conv_implementations.cpp
  src/dtype.cpp
  src/reorder.cpp
  src/batch_norm.cpp
  src/elementwise.cpp
  src/reference/gemm_reference.cpp
  src/reference/conv_reference.cpp
)
# The xsimd GEMM and batch-reduce convolution sources, compiled once per ISA with that ISA's flags (LASERNET_AVX2_FLAGS, ...).
set(LASERNET_GEMM_ISA_OBJECTS "")
foreach(isa IN ITEMS avx2 avx512)
  string(TOUPPER "${isa}" ISA)
  add_library(lasernet_gemm_${isa} OBJECT src/gemm_xsimd.cpp src/brgemm_conv_xsimd.cpp)
  target_compile_options(lasernet_gemm_${isa} PRIVATE ${LASERNET_${ISA}_FLAGS})
  target_compile_definitions(lasernet_gemm_${isa} PRIVATE LASERNET_GEMM_ISA=${isa} LASERNET_GEMM_${ISA})
  target_include_directories(lasernet_gemm_${isa} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(lasernet_gemm_${isa} PRIVATE OpenMP::OpenMP_CXX lasernet_xsimd)
  list(APPEND LASERNET_GEMM_ISA_OBJECTS $<TARGET_OBJECTS:lasernet_gemm_${isa}>)
endforeach()
# The bf16 tile is intrinsics (xsimd 8 has no bf16 type); it runs only where avx512_bf16 is active.
add_library(lasernet_brgemm_avx512_bf16 OBJECT src/brgemm_conv_bf16.cpp)
target_compile_options(lasernet_brgemm_avx512_bf16 PRIVATE ${LASERNET_AVX512_BF16_FLAGS})
target_include_directories(lasernet_brgemm_avx512_bf16 PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(lasernet_brgemm_avx512_bf16 PRIVATE OpenMP::OpenMP_CXX)
list(APPEND LASERNET_GEMM_ISA_OBJECTS $<TARGET_OBJECTS:lasernet_brgemm_avx512_bf16>)
# So is the int8 tile (vpdpbusd); it runs only where avx512_vnni is active.
add_library(lasernet_brgemm_avx512_vnni OBJECT src/brgemm_conv_int8.cpp)
target_compile_options(lasernet_brgemm_avx512_vnni PRIVATE ${LASERNET_AVX512_VNNI_FLAGS})
target_include_directories(lasernet_brgemm_avx512_vnni PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(lasernet_brgemm_avx512_vnni PRIVATE OpenMP::OpenMP_CXX)
list(APPEND LASERNET_GEMM_ISA_OBJECTS $<TARGET_OBJECTS:lasernet_brgemm_avx512_vnni>)
set(LASERNET_GEMM_ISA_OBJECTS "${LASERNET_GEMM_ISA_OBJECTS}" PARENT_SCOPE)
target_sources(lasernet_kernels PRIVATE ${LASERNET_GEMM_ISA_OBJECTS})
target_include_directories(lasernet_kernels PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(lasernet_kernels PUBLIC OpenMP::OpenMP_CXX PRIVATE lasernet_xsimd)
