cmake_minimum_required(VERSION 3.20)
project(lasernet_cpu VERSION 0.6.0 LANGUAGES C CXX)
include(GNUInstallDirs)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(LASERNET_BUILD_TESTS "Build the GoogleTest suite" ON)
option(LASERNET_BUILD_BENCH "Build the Google Benchmark executables" ON)
set(LASERNET_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address,undefined")
option(LASERNET_FUZZ "Build the libFuzzer targets (clang)" OFF)

find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(Threads REQUIRED)
# The ONNX route is optional (issue 19): only it needs libonnx-dev and protobuf, so the library and
# every other tool build without them. AUTO takes it when both are installed.
set(LASERNET_ONNX AUTO CACHE STRING "ONNX import in lasernet-convert: AUTO, ON or OFF")
set(LASERNET_HAVE_ONNX OFF)
if(CMAKE_CROSSCOMPILING)
  include(cmake/CrossDependencies.cmake)
  if(LASERNET_ONNX STREQUAL "ON")
    message(FATAL_ERROR "LASERNET_ONNX=ON: a cross build has no target protobuf and ONNX libraries")
  endif()
else()
  find_package(Eigen3 3.3 REQUIRED NO_MODULE)
  find_package(xsimd 8 REQUIRED)
  find_package(nlohmann_json 3 REQUIRED)
endif()
if(NOT LASERNET_ONNX STREQUAL "OFF" AND NOT CMAKE_CROSSCOMPILING)
  find_package(Protobuf QUIET)
  if(Protobuf_FOUND)
    find_package(ONNX CONFIG QUIET)
  endif()
  if(ONNX_FOUND)
    set(LASERNET_HAVE_ONNX ON)
  elseif(LASERNET_ONNX STREQUAL "ON")
    message(FATAL_ERROR "LASERNET_ONNX=ON, but libonnx-dev and libprotobuf-dev were not found")
  endif()
endif()
message(STATUS "lasernet-convert ONNX import: ${LASERNET_HAVE_ONNX}")

# The Python module (tools/python) is optional too: it needs pybind11 (pybind11-dev) and Debian's
# interpreter with numpy. A sanitizer build's module could not be loaded by a plain interpreter and
# a cross build has no target interpreter, so neither builds it.
set(LASERNET_PYTHON AUTO CACHE STRING "The lasernet Python module: AUTO, ON or OFF")
set(LASERNET_HAVE_PYTHON OFF)
if(NOT LASERNET_PYTHON STREQUAL "OFF" AND NOT CMAKE_CROSSCOMPILING AND NOT LASERNET_SANITIZE AND NOT LASERNET_FUZZ)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The interpreter the module is built for")
  find_package(Python 3 QUIET COMPONENTS Interpreter Development.Module)
  if(Python_FOUND)
    find_package(pybind11 CONFIG QUIET)
  endif()
  if(pybind11_FOUND)
    set(LASERNET_HAVE_PYTHON ON)
    # The module is a shared object, so every library object it links must be position
    # independent; without semantic interposition that costs the library's own calls nothing.
    set(CMAKE_POSITION_INDEPENDENT_CODE ON)
    add_compile_options(-fno-semantic-interposition)
  endif()
endif()
if(LASERNET_PYTHON STREQUAL "ON" AND NOT LASERNET_HAVE_PYTHON)
  message(FATAL_ERROR "LASERNET_PYTHON=ON, but pybind11-dev and python3-dev (or a native, unsanitised build) are missing")
endif()
message(STATUS "lasernet Python module: ${LASERNET_HAVE_PYTHON}")

# lasernet-view's pages bundle three.js from npm (tools/view/package-lock.json; install-deps.sh runs
# npm ci there). AUTO builds the viewer when that file is present.
set(LASERNET_VIEWER AUTO CACHE STRING "lasernet-view, the browser viewer: AUTO, ON or OFF")
set(LASERNET_THREE_JS ${PROJECT_SOURCE_DIR}/tools/view/node_modules/three/build/three.cjs CACHE FILEPATH
    "three.js's CommonJS build, bundled into every page lasernet-view writes")
set(LASERNET_HAVE_VIEWER OFF)
if(NOT LASERNET_VIEWER STREQUAL "OFF" AND EXISTS ${LASERNET_THREE_JS})
  set(LASERNET_HAVE_VIEWER ON)
elseif(LASERNET_VIEWER STREQUAL "ON")
  message(FATAL_ERROR "LASERNET_VIEWER=ON, but ${LASERNET_THREE_JS} is missing: run npm ci in tools/view")
endif()
message(STATUS "lasernet-view: ${LASERNET_HAVE_VIEWER}")

# The ROS 1 node (tools/ros) and lasernet-detect's bag input need Debian's roscpp and rosbag
# (install-deps.sh installs them), and gencpp and genpy for the node's messages. A sanitizer or cross build
# leaves them out (the ROS libraries are neither sanitized nor cross-built). AUTO builds them where
# found.
set(LASERNET_ROS AUTO CACHE STRING "The ROS 1 node and bag input: AUTO, ON or OFF")
set(LASERNET_HAVE_ROS OFF)
if(NOT LASERNET_ROS STREQUAL "OFF" AND NOT CMAKE_CROSSCOMPILING AND NOT LASERNET_SANITIZE AND NOT LASERNET_FUZZ)
  find_package(PkgConfig QUIET)
  if(PkgConfig_FOUND)
    pkg_check_modules(LASERNET_ROSCPP QUIET IMPORTED_TARGET roscpp)
  endif()
  find_library(LASERNET_ROSBAG_LIBRARY rosbag)
  find_library(LASERNET_ROSBAG_STORAGE_LIBRARY rosbag_storage)
  find_program(LASERNET_GENCPP gen_cpp.py PATHS /usr/lib/gencpp NO_DEFAULT_PATH)
  find_program(LASERNET_GENPY genmsg_py.py PATHS /usr/lib/genpy NO_DEFAULT_PATH)
  # rosbag/bag.h includes Debian's pluginlib, which is ROS 2's and keeps its headers (and those of
  # class_loader, ament_index_cpp, rcpputils and rcutils it includes) a folder deeper, and
  # rosbag_storage.pc requires a pluginlib.pc that Debian does not ship: so rosbag is found by
  # path.
  set(LASERNET_ROSBAG_INCLUDE_DIRS "")
  foreach(folder IN ITEMS pluginlib class_loader ament_index_cpp rcpputils rcutils)
    if(EXISTS /usr/include/${folder}/${folder})
      list(APPEND LASERNET_ROSBAG_INCLUDE_DIRS /usr/include/${folder})
    endif()
  endforeach()
  if(LASERNET_ROSCPP_FOUND AND LASERNET_ROSBAG_LIBRARY AND LASERNET_ROSBAG_STORAGE_LIBRARY AND LASERNET_GENCPP AND LASERNET_GENPY
     AND EXISTS /usr/share/std_msgs/msg/Header.msg AND EXISTS /usr/share/geometry_msgs/msg/PoseWithCovariance.msg)
    set(LASERNET_HAVE_ROS ON)
  endif()
endif()
if(LASERNET_ROS STREQUAL "ON" AND NOT LASERNET_HAVE_ROS)
  message(FATAL_ERROR "LASERNET_ROS=ON, but roscpp, rosbag, gencpp, genpy or the std_msgs and geometry_msgs definitions are "
                      "missing (tools/scripts/install-deps.sh installs them), or the build is sanitized or crossed")
endif()
message(STATUS "ROS 1 node and bag input: ${LASERNET_HAVE_ROS}")

# Debian's xsimd target drags in an xtl link dependency that is only needed for xtl's complex
# types; the kernels use xsimd as the header-only library it is.
add_library(lasernet_xsimd INTERFACE)
target_include_directories(lasernet_xsimd SYSTEM INTERFACE $<TARGET_PROPERTY:xsimd,INTERFACE_INCLUDE_DIRECTORIES>)

add_compile_options(-Wall -Wextra -Wpedantic)
if(LASERNET_SANITIZE)
  add_compile_options(-fsanitize=${LASERNET_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${LASERNET_SANITIZE})
endif()

# Per-ISA translation units get these flags; nothing else is compiled beyond the architecture's
# baseline (x86-64; armv8-a, whose NEON every AArch64 CPU has), so the library runs on any CPU of
# its architecture and picks its kernels at run time.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64|ARM64)$")
  set(LASERNET_ARCH aarch64)
  set(LASERNET_NEON_FLAGS "")
  set(LASERNET_NEON_BF16_FLAGS -march=armv8.2-a+bf16)
  set(LASERNET_NEON_DOTPROD_FLAGS -march=armv8.2-a+dotprod)
  set(LASERNET_NEON_I8MM_FLAGS -march=armv8.2-a+dotprod+i8mm)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set(LASERNET_ARCH x86_64)
  set(LASERNET_AVX2_FLAGS -mavx2 -mfma -mf16c)
  set(LASERNET_AVX512_FLAGS -mavx512f -mavx512dq -mavx512bw -mavx512vl -mavx2 -mfma -mf16c)
  set(LASERNET_AVX512_BF16_FLAGS ${LASERNET_AVX512_FLAGS} -mavx512bf16)
  set(LASERNET_AVX512_VNNI_FLAGS ${LASERNET_AVX512_FLAGS} -mavx512vnni)
else()
  message(FATAL_ERROR "lasernet-cpu builds for x86-64 and AArch64, not ${CMAKE_SYSTEM_PROCESSOR}")
endif()
message(STATUS "lasernet-cpu kernels for ${LASERNET_ARCH}")

if(LASERNET_FUZZ)
  # Coverage instrumentation everywhere; only the fuzz executables link libFuzzer's main.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

add_subdirectory(kernels)
add_subdirectory(model_io)
add_subdirectory(engine)
add_subdirectory(detector)
add_subdirectory(tools)

if(LASERNET_BUILD_TESTS)
  enable_testing()
  if(NOT CMAKE_CROSSCOMPILING)
    find_package(GTest REQUIRED)
  endif()
  add_subdirectory(tests)
endif()
if(LASERNET_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
# The benchmarks time x86 peers (oneDNN, PyTorch) against x86 peak loops; no ARM core is here to
# time an AArch64 build on.
if(LASERNET_BUILD_BENCH AND NOT LASERNET_ARCH STREQUAL "x86_64")
  message(STATUS "benchmarks: x86-64 only, not built for ${LASERNET_ARCH}")
  set(LASERNET_BUILD_BENCH OFF)
endif()
if(LASERNET_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

# The one archive an embedding application links: every library module in one liblasernet.a.
add_library(lasernet STATIC
  $<TARGET_OBJECTS:lasernet_kernels>
  ${LASERNET_GEMM_ISA_OBJECTS}
  $<TARGET_OBJECTS:lasernet_model_io>
  $<TARGET_OBJECTS:lasernet_engine>
  $<TARGET_OBJECTS:lasernet_detector>
)
target_include_directories(lasernet PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/kernels/include>
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/model_io/include>
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/engine/include>
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/detector/include>
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/detector/c_api/include>
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(lasernet PUBLIC OpenMP::OpenMP_CXX)
add_library(LaserNet::lasernet ALIAS lasernet)

# cmake --install: the archive, the public headers only (no kernel, graph or converter internals),
# a CMake package (find_package(LaserNet)) and a pkg-config file.
include(CMakePackageConfigHelpers)
install(TARGETS lasernet EXPORT LaserNetTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(FILES detector/c_api/include/lasernet/lasernet.h ${PROJECT_BINARY_DIR}/generated/lasernet/version.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/lasernet)
install(FILES
  detector/include/lasernet/detector/detector.h detector/include/lasernet/detector/detector_config.h
  detector/include/lasernet/detector/postprocess.h detector/include/lasernet/detector/head_decoder.h
  detector/include/lasernet/detector/box.h detector/include/lasernet/detector/range_image.h
  detector/include/lasernet/detector/point_cloud_io.h detector/include/lasernet/detector/point_fields.h
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/lasernet/detector)
install(FILES engine/include/lasernet/engine/network.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/lasernet/engine)
install(FILES model_io/include/lasernet/model_io/model_config.h model_io/include/lasernet/model_io/weight_file.h
        model_io/include/lasernet/model_io/format_error.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/lasernet/model_io)
install(EXPORT LaserNetTargets NAMESPACE LaserNet:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/LaserNet)
configure_package_config_file(cmake/LaserNetConfig.cmake.in ${PROJECT_BINARY_DIR}/LaserNetConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/LaserNet)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/LaserNetConfigVersion.cmake COMPATIBILITY SameMajorVersion)
install(FILES ${PROJECT_BINARY_DIR}/LaserNetConfig.cmake ${PROJECT_BINARY_DIR}/LaserNetConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/LaserNet)
configure_file(cmake/lasernet.pc.in ${PROJECT_BINARY_DIR}/lasernet.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/lasernet.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

add_subdirectory(examples)
