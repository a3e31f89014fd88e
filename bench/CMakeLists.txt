add_executable(lasernet_bench_kernels
  bench_gemm.cpp
  bench_conv.cpp
  peak_fma.cpp
  peak_fma_avx2.cpp
  peak_fma_avx512.cpp
  peak_bf16.cpp
  peak_vnni.cpp
  eigen_gemm.cpp
)
set_source_files_properties(peak_fma_avx2.cpp PROPERTIES COMPILE_OPTIONS "${LASERNET_AVX2_FLAGS}")
set_source_files_properties(peak_fma_avx512.cpp eigen_gemm.cpp PROPERTIES COMPILE_OPTIONS "${LASERNET_AVX512_FLAGS}")
set_source_files_properties(peak_bf16.cpp PROPERTIES COMPILE_OPTIONS "${LASERNET_AVX512_BF16_FLAGS}")
set_source_files_properties(peak_vnni.cpp PROPERTIES COMPILE_OPTIONS "${LASERNET_AVX512_VNNI_FLAGS}")
target_link_libraries(lasernet_bench_kernels PRIVATE lasernet_kernels benchmark::benchmark_main lasernet_xsimd Eigen3::Eigen OpenMP::OpenMP_CXX)
# GCC 12's AVX-512 intrinsic headers trip -Wmaybe-uninitialized inside Eigen's kernels.
set_source_files_properties(eigen_gemm.cpp PROPERTIES COMPILE_OPTIONS "${LASERNET_AVX512_FLAGS};-Wno-maybe-uninitialized")

add_executable(lasernet_bench_sweep bench_sweep.cpp)
target_include_directories(lasernet_bench_sweep PRIVATE ${PROJECT_SOURCE_DIR}/tests/detector)
target_compile_definitions(lasernet_bench_sweep PRIVATE LASERNET_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
target_link_libraries(lasernet_bench_sweep PRIVATE lasernet_detector benchmark::benchmark_main)

# The measurement behind the Winograd cost model: the engine's Winograd against its direct kernel.
add_executable(lasernet_winograd_crossover winograd_crossover.cpp)
target_link_libraries(lasernet_winograd_crossover PRIVATE lasernet_kernels OpenMP::OpenMP_CXX)

add_executable(lasernet_soak soak_detector.cpp)
target_include_directories(lasernet_soak PRIVATE ${PROJECT_SOURCE_DIR}/tests/detector)
target_link_libraries(lasernet_soak PRIVATE lasernet_detector)

# The driver of an A/B of two builds in one process (tools/scripts/ab-conv2d.sh). The script
# compiles the layer module it loads against each build with one command line, so that neither
# build's kernels land at a different place in its module (docs/log/performance.md, "Figures
# moved from code comments").
add_executable(lasernet_ab_conv2d ab/ab_conv2d.cpp)
target_include_directories(lasernet_ab_conv2d PRIVATE ${PROJECT_SOURCE_DIR}/kernels/include ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(lasernet_ab_conv2d PRIVATE ${CMAKE_DL_LIBS})

# oneDNN is a benchmark-only peer (docs/performance.md): found here, linked by these programs only,
# and skipped where libdnnl-dev is missing.
# Debian's dnnl-config.cmake demands OpenCL's development files, which the CPU engine does not
# use, so the header and library are found directly.
find_path(LASERNET_DNNL_INCLUDE_DIR oneapi/dnnl/dnnl.hpp)
find_library(LASERNET_DNNL_LIBRARY dnnl)
if(LASERNET_DNNL_INCLUDE_DIR AND LASERNET_DNNL_LIBRARY)
  add_executable(lasernet_conv_layers_vs_onednn conv_layers_vs_onednn.cpp peak_fma.cpp peak_fma_avx2.cpp peak_fma_avx512.cpp peak_bf16.cpp peak_vnni.cpp)
  target_include_directories(lasernet_conv_layers_vs_onednn PRIVATE ${LASERNET_DNNL_INCLUDE_DIR})
  target_link_libraries(lasernet_conv_layers_vs_onednn PRIVATE lasernet_engine ${LASERNET_DNNL_LIBRARY} OpenMP::OpenMP_CXX)
  add_executable(lasernet_network_onednn network_onednn.cpp peak_fma.cpp peak_fma_avx2.cpp peak_fma_avx512.cpp peak_bf16.cpp peak_vnni.cpp)
  target_include_directories(lasernet_network_onednn PRIVATE ${LASERNET_DNNL_INCLUDE_DIR})
  target_link_libraries(lasernet_network_onednn PRIVATE lasernet_engine ${LASERNET_DNNL_LIBRARY} OpenMP::OpenMP_CXX)
else()
  message(STATUS "oneDNN (libdnnl-dev) not found: the oneDNN peer benchmarks are not built")
endif()
