# Compute kernels: fp32, bf16 and int8, NCHW and NHWC, no knowledge of graphs or files. Per-ISA sources are compiled with
# their ISA's flags; everything else with the architecture's baseline (x86-64, or armv8-a).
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
# The xsimd GEMM and batch-reduce convolution sources, compiled once per vector ISA with that ISA's
# flags (LASERNET_AVX2_FLAGS, ...); the dot-product tiles are intrinsics (xsimd 8 has no bf16 or
# int8 dot products), one source per extension, each run only where its extension is active.
set(LASERNET_GEMM_ISA_OBJECTS "")
function(lasernet_isa_object name flags)
  add_library(${name} OBJECT ${ARGN})
  target_compile_options(${name} PRIVATE ${flags})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(${name} PRIVATE OpenMP::OpenMP_CXX lasernet_xsimd)
  set(LASERNET_GEMM_ISA_OBJECTS ${LASERNET_GEMM_ISA_OBJECTS} $<TARGET_OBJECTS:${name}> PARENT_SCOPE)
endfunction()
if(LASERNET_ARCH STREQUAL "aarch64")
  lasernet_isa_object(lasernet_gemm_neon "${LASERNET_NEON_FLAGS}" src/gemm_xsimd.cpp src/brgemm_conv_xsimd.cpp)
  target_compile_definitions(lasernet_gemm_neon PRIVATE LASERNET_GEMM_ISA=neon LASERNET_GEMM_NEON)
  lasernet_isa_object(lasernet_brgemm_neon_bf16 "${LASERNET_NEON_BF16_FLAGS}" src/brgemm_conv_neon_bf16.cpp)
  lasernet_isa_object(lasernet_brgemm_neon_dotprod "${LASERNET_NEON_DOTPROD_FLAGS}" src/brgemm_conv_neon_dotprod.cpp)
  lasernet_isa_object(lasernet_brgemm_neon_i8mm "${LASERNET_NEON_I8MM_FLAGS}" src/brgemm_conv_neon_i8mm.cpp)
else()
  foreach(isa IN ITEMS avx2 avx512)
    string(TOUPPER "${isa}" ISA)
    lasernet_isa_object(lasernet_gemm_${isa} "${LASERNET_${ISA}_FLAGS}" src/gemm_xsimd.cpp src/brgemm_conv_xsimd.cpp)
    target_compile_definitions(lasernet_gemm_${isa} PRIVATE LASERNET_GEMM_ISA=${isa} LASERNET_GEMM_${ISA})
  endforeach()
  lasernet_isa_object(lasernet_brgemm_avx512_bf16 "${LASERNET_AVX512_BF16_FLAGS}" src/brgemm_conv_bf16.cpp)
  lasernet_isa_object(lasernet_brgemm_avx512_vnni "${LASERNET_AVX512_VNNI_FLAGS}" src/brgemm_conv_int8.cpp)
endif()
set(LASERNET_GEMM_ISA_OBJECTS "${LASERNET_GEMM_ISA_OBJECTS}" PARENT_SCOPE)
target_sources(lasernet_kernels PRIVATE ${LASERNET_GEMM_ISA_OBJECTS})
target_include_directories(lasernet_kernels PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(lasernet_kernels PUBLIC OpenMP::OpenMP_CXX PRIVATE lasernet_xsimd)
