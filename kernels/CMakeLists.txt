# Compute kernels: fp32, bf16 and int8, NCHW and NHWC, no knowledge of graphs or files. Per-ISA sources are compiled with
# their ISA's flags; everything else with the architecture's baseline (x86-64, or armv8-a).
# One folder per family (docs/architecture.md): cpu/ (features, threads, argument checks), conv/
# (the implementation interface and what variants share), brgemm/ (batch-reduce GEMM over NHWC),
# gemm/ (im2col + SGEMM over NCHW), winograd/ (F(4x4, 3x3) over NHWC), ops/ (reorders, element-wise),
# reference/ (the plain twins).
add_library(lasernet_kernels STATIC
  src/conv_implementation_list.cpp
  src/cpu/isa.cpp
  src/conv/conv_implementations.cpp
  src/conv/conv_variant.cpp
  src/gemm/gemm.cpp
  src/gemm/gemm_scalar.cpp
  src/gemm/conv2d.cpp
  src/gemm/conv_transpose2d.cpp
  src/gemm/im2col_gemm_f32_nchw.cpp
  src/ops/dtype.cpp
  src/ops/reorder.cpp
  src/ops/batch_norm.cpp
  src/ops/elementwise.cpp
  src/winograd/winograd_plan.cpp
  src/reference/gemm_reference.cpp
  src/reference/conv_reference.cpp
  src/reference/reference_f32_nhwc.cpp
  src/reference/winograd_reference.cpp
)
# The xsimd GEMM, batch-reduce and Winograd convolution sources, compiled once per vector ISA with that ISA's
# flags (LASERNET_AVX2_FLAGS, ...); the dot-product tiles are intrinsics (xsimd 8 has no bf16 or
# int8 dot products), one variant file per extension, each run only where its extension is active.
set(LASERNET_GEMM_ISA_OBJECTS "")
# Each ISA object with the namespace its code must stay in, for tests/kernels/isa_objects_keep_their_code.py:
# the object library lasernet_gemm_avx2 (or lasernet_brgemm_avx2) holds lasernet::kernels::detail::avx2.
set(LASERNET_ISA_OBJECT_NAMESPACES "")
function(lasernet_isa_object name flags)
  add_library(${name} OBJECT ${ARGN})
  target_compile_options(${name} PRIVATE ${flags})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(${name} PRIVATE OpenMP::OpenMP_CXX lasernet_xsimd)
  set(LASERNET_GEMM_ISA_OBJECTS ${LASERNET_GEMM_ISA_OBJECTS} $<TARGET_OBJECTS:${name}> PARENT_SCOPE)
  string(REGEX REPLACE "^lasernet_(br)?gemm_" "" namespace ${name})
  set(LASERNET_ISA_OBJECT_NAMESPACES ${LASERNET_ISA_OBJECT_NAMESPACES} --isa ${namespace} $<TARGET_OBJECTS:${name}>
      PARENT_SCOPE)
endfunction()
if(LASERNET_ARCH STREQUAL "aarch64")
  lasernet_isa_object(lasernet_gemm_neon "${LASERNET_NEON_FLAGS}" src/gemm/gemm_xsimd.cpp src/brgemm/brgemm_f32_xsimd.cpp
    src/winograd/winograd_f32_xsimd.cpp)
  target_compile_definitions(lasernet_gemm_neon PRIVATE LASERNET_GEMM_ISA=neon LASERNET_GEMM_NEON)
  lasernet_isa_object(lasernet_brgemm_neon_bf16 "${LASERNET_NEON_BF16_FLAGS}" src/brgemm/brgemm_bf16_4x24_neon_bf16.cpp)
  lasernet_isa_object(lasernet_brgemm_neon_dotprod "${LASERNET_NEON_DOTPROD_FLAGS}" src/brgemm/brgemm_u8s8_4x16_neon_dotprod.cpp)
  lasernet_isa_object(lasernet_brgemm_neon_i8mm "${LASERNET_NEON_I8MM_FLAGS}" src/brgemm/brgemm_u8s8_4x24_neon_i8mm.cpp)
else()
  foreach(isa IN ITEMS avx2 avx512)
    string(TOUPPER "${isa}" ISA)
    lasernet_isa_object(lasernet_gemm_${isa} "${LASERNET_${ISA}_FLAGS}" src/gemm/gemm_xsimd.cpp src/brgemm/brgemm_f32_xsimd.cpp
      src/winograd/winograd_f32_xsimd.cpp)
    target_compile_definitions(lasernet_gemm_${isa} PRIVATE LASERNET_GEMM_ISA=${isa} LASERNET_GEMM_${ISA})
  endforeach()
  lasernet_isa_object(lasernet_brgemm_avx512_bf16 "${LASERNET_AVX512_BF16_FLAGS}" src/brgemm/brgemm_bf16_6x64_avx512_bf16.cpp)
  lasernet_isa_object(lasernet_brgemm_avx512_vnni "${LASERNET_AVX512_VNNI_FLAGS}" src/brgemm/brgemm_u8s8_6x64_avx512_vnni.cpp)
endif()
set(LASERNET_GEMM_ISA_OBJECTS "${LASERNET_GEMM_ISA_OBJECTS}" PARENT_SCOPE)
set(LASERNET_ISA_OBJECT_NAMESPACES "${LASERNET_ISA_OBJECT_NAMESPACES}" PARENT_SCOPE)
target_sources(lasernet_kernels PRIVATE ${LASERNET_GEMM_ISA_OBJECTS})
target_include_directories(lasernet_kernels PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_include_directories(lasernet_kernels PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(lasernet_kernels PUBLIC OpenMP::OpenMP_CXX PRIVATE lasernet_xsimd)
