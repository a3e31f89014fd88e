include(GoogleTest)

# What a test script launches by path. CMake runs its own test executables under
# CMAKE_CROSSCOMPILING_EMULATOR, but not the programs a Python script starts, so a cross build
# gives the scripts wrapper scripts that start each tool under the emulator, laid out as the build
# folder lays out the tools (scripts that take --bin look for <bin>/<folder>/<tool>).
set(LASERNET_TOOLS_BIN ${PROJECT_BINARY_DIR}/tools)
if(CMAKE_CROSSCOMPILING_EMULATOR)
  set(LASERNET_TOOLS_BIN ${CMAKE_CURRENT_BINARY_DIR}/emulated/tools)
  list(JOIN CMAKE_CROSSCOMPILING_EMULATOR "\" \"" lasernet_emulator)
endif()
function(lasernet_runnable var target)
  if(CMAKE_CROSSCOMPILING_EMULATOR)
    get_target_property(folder ${target} BINARY_DIR)
    file(RELATIVE_PATH relative ${PROJECT_BINARY_DIR} ${folder})
    set(wrapper ${CMAKE_CURRENT_BINARY_DIR}/emulated/${relative}/${target})
    file(GENERATE OUTPUT ${wrapper}
         CONTENT "#!/bin/sh\nexec \"${lasernet_emulator}\" \"$<TARGET_FILE:${target}>\" \"$@\"\n"
         FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
    set(${var} ${wrapper} PARENT_SCOPE)
  else()
    set(${var} $<TARGET_FILE:${target}> PARENT_SCOPE)
  endif()
endfunction()
# Under qemu the network runs hundreds of times slower than natively (docs/log/performance.md,
# "Figures moved from code comments"): the scripts' per-tool timeouts stretch, the parity test
# leaves out the full-size LaserNet (77 GMAC), and the tests that run the detector over many sweeps
# or many hostile inputs are labelled emulated-slow, which tools/scripts/run-tests.sh leaves out of
# a cross build's run (ctest -L emulated-slow runs them, in hours of emulated CPU time). The
# tests labelled dispatch are the ones run again on CPUs with fewer extensions
# (LASERNET_QEMU_CPU=neoverse-n1: dotprod alone; cortex-a57: none).
# The Python tests run under pytest with the options of tests/conftest.py: the build's tools, and
# whether they run under an emulator (--emulated: longer timeouts, no full-size LaserNet) or with
# sanitizers (--sanitized: smaller models and scopes).
set(lasernet_pytest /usr/bin/python3 -m pytest -q -s -c ${PROJECT_SOURCE_DIR}/pyproject.toml)
set(lasernet_pytest_build --bin ${LASERNET_TOOLS_BIN} --arch ${LASERNET_ARCH})
if(CMAKE_CROSSCOMPILING_EMULATOR)
  list(APPEND lasernet_pytest_build --emulated)
endif()
if(LASERNET_SANITIZE)
  list(APPEND lasernet_pytest_build --sanitized)
endif()
set(LASERNET_LONG_TEST_PROPERTIES TIMEOUT 900)
if(CMAKE_CROSSCOMPILING_EMULATOR)
  # 60 sweeps in fp32, then 60 more for a low-precision comparison (bf16's slower still, qemu's
  # BFMMLA being slow; int8's after its calibration): hours each under emulation.
  set(LASERNET_LONG_TEST_PROPERTIES LABELS emulated-slow TIMEOUT 21600)
endif()
foreach(tool IN ITEMS lasernet-calibrate lasernet-convert lasernet-detect lasernet-eval lasernet-infer lasernet-label-uncertainty
                      lasernet-quantize lasernet-sim lasernet-train-regression)
  string(REPLACE "-" "_" variable "${tool}")
  lasernet_runnable(${variable} ${tool})
endforeach()

add_executable(lasernet_kernel_tests
  kernels/gemm_test.cpp
  kernels/isa_test.cpp
  kernels/conv_test.cpp
  kernels/conv_implementations_test.cpp
  kernels/winograd_test.cpp
  kernels/batch_norm_test.cpp
  kernels/elementwise_test.cpp
)
target_link_libraries(lasernet_kernel_tests PRIVATE lasernet_kernels GTest::gtest_main)
gtest_discover_tests(lasernet_kernel_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS dispatch)
# Release only, the build that is deployed: at -O3 the ISA objects' inline functions are all
# inlined, and this test checks that they stay so. At -O0 or -O1 (Debug, the sanitizer build) the
# compiler emits small helpers (std::array::operator[], one-line members) out of line in every
# object, so those builds do not carry the guarantee (docs/architecture.md, "Run-time dispatch").
if(CMAKE_BUILD_TYPE STREQUAL "Release")
  add_test(NAME kernels.isa_objects_keep_their_code
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/kernels/isa_objects_keep_their_code.py --nm ${CMAKE_NM}
                   ${LASERNET_ISA_OBJECT_NAMESPACES}
           COMMAND_EXPAND_LISTS)
endif()

add_executable(lasernet_model_io_tests
  model_io/crc32_test.cpp
  model_io/model_config_test.cpp
  model_io/graph_spec_test.cpp
  model_io/weight_file_test.cpp
  model_io/npy_test.cpp
  model_io/file_bytes_test.cpp
  model_io/atomic_file_test.cpp
)
target_link_libraries(lasernet_model_io_tests PRIVATE lasernet_model_io nlohmann_json::nlohmann_json GTest::gmock GTest::gtest_main)
target_compile_definitions(lasernet_model_io_tests PRIVATE LASERNET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(lasernet_model_io_tests DISCOVERY_TIMEOUT 60)

add_executable(lasernet_engine_tests
  engine/network_test.cpp
  engine/int8_test.cpp
  engine/memory_planner_test.cpp
  engine/graph_test.cpp
  engine/passes_test.cpp
)
target_link_libraries(lasernet_engine_tests PRIVATE lasernet_engine nlohmann_json::nlohmann_json GTest::gmock GTest::gtest_main)
target_include_directories(lasernet_engine_tests PRIVATE ${PROJECT_SOURCE_DIR}/engine/src)
gtest_discover_tests(lasernet_engine_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS dispatch)

# The AArch64 micro-kernels' inner loops under llvm-mca-16's Neoverse N2 model, at least 90% of its
# multiply-accumulate issue rate (bench/aarch64_pipeline_model.py; docs/performance.md).
if(LASERNET_ARCH STREQUAL "aarch64" AND CMAKE_CROSSCOMPILING)
  add_test(NAME aarch64.pipeline_model
    COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/bench/aarch64_pipeline_model.py --build ${PROJECT_BINARY_DIR} --check 0.90)
  set_tests_properties(aarch64.pipeline_model PROPERTIES TIMEOUT 600)
endif()

# Replaces the global allocation functions, so it is an executable of its own.
add_executable(lasernet_run_allocation_test engine/run_allocation_test.cpp)
target_link_libraries(lasernet_run_allocation_test PRIVATE lasernet_detector GTest::gtest_main)
gtest_discover_tests(lasernet_run_allocation_test DISCOVERY_TIMEOUT 60)

# PyTorch parity and refusal of malicious checkpoints, end to end through the two CLIs.
add_test(NAME parity.pytorch_reference
  COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/parity/parity_test.py ${lasernet_pytest_build}
    --work ${CMAKE_CURRENT_BINARY_DIR}/parity)
set_tests_properties(parity.pytorch_reference PROPERTIES TIMEOUT 900)

# The ONNX route of lasernet-convert (issue 19), where the build has it.
if(LASERNET_HAVE_ONNX)
  add_executable(lasernet_onnx_import_tests tools/onnx_import_test.cpp)
  target_link_libraries(lasernet_onnx_import_tests PRIVATE lasernet_convert onnx_proto GTest::gmock GTest::gtest_main)
  gtest_discover_tests(lasernet_onnx_import_tests DISCOVERY_TIMEOUT 60)
  add_test(NAME parity.onnx_import
    COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/parity/onnx_parity_test.py ${lasernet_pytest_build}
      --work ${CMAKE_CURRENT_BINARY_DIR}/onnx-parity)
  set_tests_properties(parity.onnx_import PROPERTIES TIMEOUT 900)
endif()

# Hostile and careless inputs to the command-line tools, end to end (issue 17's cases).
add_test(NAME tools.hostile_inputs
  COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/tools/hostile_inputs_test.py ${lasernet_pytest_build}
    --work ${CMAKE_CURRENT_BINARY_DIR}/hostile-inputs)
set_tests_properties(tools.hostile_inputs PROPERTIES ${LASERNET_LONG_TEST_PROPERTIES})

# KITTI label files as KITTI's tools read them, against the JSON of the same 10 sweeps: clipped to
# the image, boxes out of view left out, the heading kept. The geometry does not depend on the CPU
# (kitti_labels_test.cpp runs everywhere), so the 30 detector runs are left to the native Release
# build (under sanitizers or qemu each sweep takes 10-23 s).
if(NOT LASERNET_SANITIZE AND NOT CMAKE_CROSSCOMPILING)
  add_test(NAME tools.kitti_output
    COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/tools/kitti_output_test.py ${lasernet_pytest_build}
      --work ${CMAKE_CURRENT_BINARY_DIR}/kitti-output)
endif()

# A folder run as a fleet's logs use it (issue 47): interrupted and resumed, sharded, in jobs, its
# progress on a terminal, out of memory (tools.folder_run); into a filesystem that fills, where a
# tmpfs can be mounted, skipped (77) where it cannot (tools.folder_full_disk, sized by the shipped
# model's outputs). Under sanitizers the shipped model takes some 10 s a sweep, so tools.folder_run
# runs a random 4-channel model on 20 sweeps without the memory limit (the sanitizers' shadow memory
# needs terabytes of address space), and tools.folder_full_disk is left to the other builds.
set(lasernet_folder_cases run)
if(NOT LASERNET_SANITIZE)
  list(APPEND lasernet_folder_cases full_disk)
endif()
foreach(folder_case IN LISTS lasernet_folder_cases)
  add_test(NAME tools.folder_${folder_case}
    COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/tools/folder_run_test.py::test_folder_${folder_case}
      ${lasernet_pytest_build} --work ${CMAKE_CURRENT_BINARY_DIR}/folder-${folder_case})
  set_tests_properties(tools.folder_${folder_case} PROPERTIES SKIP_RETURN_CODE 77 ${LASERNET_LONG_TEST_PROPERTIES})
endforeach()

# lasernet-view's page in headless Chromium (issue 46): Debian's chromium driven by puppeteer-core
# from tools/view/node_modules (install-deps.sh). The page does not depend on the CPU the tool ran
# on, so a cross build leaves it to the native ones, and a sanitizer build (where each of its seven
# detector runs takes some 10 s) to the Release one.
if(LASERNET_HAVE_VIEWER AND NOT CMAKE_CROSSCOMPILING AND NOT LASERNET_SANITIZE)
  find_program(LASERNET_NODE node)
  find_program(LASERNET_CHROMIUM chromium)
  if(LASERNET_NODE AND LASERNET_CHROMIUM)
    add_test(NAME browser.viewer
      COMMAND ${LASERNET_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/view/viewer_test.mjs
        --view $<TARGET_FILE:lasernet-view> --detect ${lasernet_detect} --sim ${lasernet_sim} --eval ${lasernet_eval}
        --model ${PROJECT_SOURCE_DIR}/models/lasernet-small.lnw --chromium ${LASERNET_CHROMIUM}
        --work ${CMAKE_CURRENT_BINARY_DIR}/viewer)
    set_tests_properties(browser.viewer PROPERTIES LABELS browser TIMEOUT 600)
  else()
    message(WARNING "node or chromium missing (tools/scripts/install-deps.sh installs them): no browser test")
  endif()
endif()

add_executable(lasernet_convert_tests
  tools/pickle_reader_test.cpp
  tools/checkpoint_test.cpp
)
target_link_libraries(lasernet_convert_tests PRIVATE lasernet_convert nlohmann_json::nlohmann_json GTest::gmock GTest::gtest_main)
gtest_discover_tests(lasernet_convert_tests DISCOVERY_TIMEOUT 60)

add_executable(lasernet_tool_common_tests tools/argument_reader_test.cpp)
target_include_directories(lasernet_tool_common_tests PRIVATE ${PROJECT_SOURCE_DIR}/tools/common)
target_link_libraries(lasernet_tool_common_tests PRIVATE GTest::gtest_main)
gtest_discover_tests(lasernet_tool_common_tests DISCOVERY_TIMEOUT 60)

add_executable(lasernet_folder_run_tests tools/folder_run_helpers_test.cpp)
target_link_libraries(lasernet_folder_run_tests PRIVATE lasernet_folder_run GTest::gtest_main)
gtest_discover_tests(lasernet_folder_run_tests DISCOVERY_TIMEOUT 60)

add_executable(lasernet_kitti_labels_tests tools/kitti_labels_test.cpp)
target_link_libraries(lasernet_kitti_labels_tests PRIVATE lasernet_kitti_labels GTest::gmock GTest::gtest_main)
gtest_discover_tests(lasernet_kitti_labels_tests DISCOVERY_TIMEOUT 60)

add_executable(lasernet_detector_tests
  detector/box_test.cpp
  detector/polygon_test.cpp
  detector/lzf_test.cpp
  detector/range_image_test.cpp
  detector/postprocess_test.cpp
  detector/motion_direction_test.cpp
  detector/mean_shift_test.cpp
  detector/head_decoder_test.cpp
  detector/detector_test.cpp
  detector/point_cloud_io_test.cpp
  detector/point_fields_test.cpp
  detector/detector_config_test.cpp
)
target_link_libraries(lasernet_detector_tests PRIVATE lasernet_detector nlohmann_json::nlohmann_json GTest::gmock GTest::gtest_main)
target_compile_definitions(lasernet_detector_tests PRIVATE LASERNET_VELODYNE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data/velodyne")
gtest_discover_tests(lasernet_detector_tests DISCOVERY_TIMEOUT 60)

add_executable(decode_dump detector/decode_dump.cpp)
target_link_libraries(decode_dump PRIVATE lasernet_detector)
lasernet_runnable(decode_dump_runnable decode_dump)
add_test(NAME parity.decoding
  COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/parity/decode_parity_test.py
    --dump ${decode_dump_runnable} --work ${CMAKE_CURRENT_BINARY_DIR}/decode-parity)

add_executable(lasernet_c_api_tests c_api/c_api_test.cpp)
target_link_libraries(lasernet_c_api_tests PRIVATE lasernet_detector GTest::gmock GTest::gtest_main)
gtest_discover_tests(lasernet_c_api_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS dispatch)

# The installed package, consumed the way an application would (not meaningful under sanitizers,
# whose runtime the consumer would have to link too).
if(NOT LASERNET_SANITIZE)
  set(lasernet_embed_cross "")
  if(CMAKE_CROSSCOMPILING)
    set(lasernet_embed_cross ${CMAKE_TOOLCHAIN_FILE} ${CMAKE_C_COMPILER} ${CMAKE_CROSSCOMPILING_EMULATOR})
  endif()
  add_test(NAME package.install_and_embed
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/package/embed_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
      ${CMAKE_CURRENT_BINARY_DIR}/package ${lasernet_convert} ${lasernet_embed_cross})
  set_tests_properties(package.install_and_embed PROPERTIES TIMEOUT 600)
endif()

find_program(VALGRIND valgrind)
if(VALGRIND AND NOT LASERNET_SANITIZE AND NOT CMAKE_CROSSCOMPILING)
  add_test(NAME valgrind.detect_memcheck
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/valgrind/detect_memcheck.sh ${PROJECT_SOURCE_DIR}
      ${CMAKE_CURRENT_BINARY_DIR}/valgrind ${lasernet_convert} ${lasernet_detect})
  set_tests_properties(valgrind.detect_memcheck PROPERTIES TIMEOUT 900)
endif()

add_executable(lasernet_training_tests training/loss_test.cpp training/noisy_regression_test.cpp)
target_link_libraries(lasernet_training_tests PRIVATE lasernet_training GTest::gtest_main)
gtest_discover_tests(lasernet_training_tests DISCOVERY_TIMEOUT 60)
add_executable(loss_dump training/loss_dump.cpp)
target_link_libraries(loss_dump PRIVATE lasernet_training lasernet_model_io)
lasernet_runnable(loss_dump_runnable loss_dump)
add_test(NAME parity.losses
  COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/parity/loss_parity_test.py
    --dump ${loss_dump_runnable} --work ${CMAKE_CURRENT_BINARY_DIR}/loss-parity)

add_executable(lasernet_label_uncertainty_tests label_uncertainty/label_uncertainty_test.cpp)
target_link_libraries(lasernet_label_uncertainty_tests PRIVATE lasernet_label_uncertainty GTest::gmock GTest::gtest_main)
gtest_discover_tests(lasernet_label_uncertainty_tests DISCOVERY_TIMEOUT 60)

add_executable(lasernet_evaluation_tests evaluation/evaluation_test.cpp)
target_link_libraries(lasernet_evaluation_tests PRIVATE lasernet_evaluation GTest::gtest_main)
gtest_discover_tests(lasernet_evaluation_tests DISCOVERY_TIMEOUT 60)

add_executable(lasernet_sim_tests sim/sim_test.cpp)
target_link_libraries(lasernet_sim_tests PRIVATE lasernet_sim GTest::gtest_main)
gtest_discover_tests(lasernet_sim_tests DISCOVERY_TIMEOUT 60)

add_test(NAME method.label_uncertainty_on_sim
  COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/label_uncertainty_on_sim_test.py ${lasernet_pytest_build}
    --work ${CMAKE_CURRENT_BINARY_DIR}/label-uncertainty)
add_test(NAME method.eval_on_sim
  COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/eval_on_sim_test.py ${lasernet_pytest_build}
    --work ${CMAKE_CURRENT_BINARY_DIR}/eval-on-sim)
# The Python module against the tools it must agree with (tests/python), alone on the machine: one
# of its checks times two detectors in two Python threads against one after the other.
if(LASERNET_HAVE_PYTHON)
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/python-module)
  add_test(NAME python.module
    COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/python --bin ${PROJECT_BINARY_DIR}/tools
      --work ${CMAKE_CURRENT_BINARY_DIR}/python-module)
  set_tests_properties(python.module PROPERTIES RUN_SERIAL TRUE ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python")
  add_test(NAME python.pip_install
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/python/pip_install_test.sh ${PROJECT_SOURCE_DIR}
      ${CMAKE_CURRENT_BINARY_DIR}/pip-install)
  set_tests_properties(python.pip_install PROPERTIES TIMEOUT 1200)
endif()
# The ROS node on its own roscore (tests/ros): bags played into it, its output recorded and compared
# with lasernet-detect's; alone on the machine, since it checks that the node keeps up with 10 Hz.
if(LASERNET_HAVE_ROS)
  add_test(NAME ros.node
    COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/ros/ros_node_test.py ${lasernet_pytest_build}
      --work ${CMAKE_CURRENT_BINARY_DIR}/ros-node)
  set_tests_properties(ros.node PROPERTIES LABELS ros RUN_SERIAL TRUE TIMEOUT 600)
endif()
add_test(NAME method.calibrate_on_sim
  COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/calibrate_on_sim_test.py ${lasernet_pytest_build}
    --work ${CMAKE_CURRENT_BINARY_DIR}/calibrate-on-sim)
add_test(NAME method.training_on_sim
  COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/training_on_sim_test.py ${lasernet_pytest_build}
    --work ${CMAKE_CURRENT_BINARY_DIR}/training-on-sim)
add_test(NAME method.trainer_losses
  COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/trainer_losses_test.py)
add_test(NAME method.phase_upsampling
  COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/phase_upsampling_test.py)
add_test(NAME method.box_errors
  COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/box_errors_test.py)
add_test(NAME method.label_anchor_fit
  COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/label_anchor_fit_test.py)

# The shipped model through the C++ pipeline on the fixed held-out set (docs/results.md).
if(NOT LASERNET_SANITIZE)
  # Data-parallel training under torchrun (2 gloo processes) against gradient accumulation; Python
  # only, so the sanitizer and cross builds have nothing to add to it.
  if(NOT CMAKE_CROSSCOMPILING)
    add_test(NAME method.ddp_training
      COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/ddp_test.py --work ${CMAKE_CURRENT_BINARY_DIR}/ddp)
    set_tests_properties(method.ddp_training PROPERTIES TIMEOUT 600)
    # The fake-quantized network of quantization-aware training against the engine's int8, and the
    # trainer's --quantization-aware path.
    add_test(NAME method.quantization_aware
      COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/quantization_aware_test.py ${lasernet_pytest_build}
        --work ${CMAKE_CURRENT_BINARY_DIR}/quantization-aware)
    set_tests_properties(method.quantization_aware PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77)
    # The trainer's prepare step with another scene than the simulator's defaults.
    add_test(NAME method.prepare_scene
      COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/prepare_scene_test.py ${lasernet_pytest_build}
        --work ${CMAKE_CURRENT_BINARY_DIR}/prepare-scene)
    # The ablation campaign's ledger: a run stopped by its budget, resumed, finished and scored.
    add_test(NAME method.ablation_campaign
      COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/ablation_campaign_test.py ${lasernet_pytest_build}
        --work ${CMAKE_CURRENT_BINARY_DIR}/ablation-campaign)
    set_tests_properties(method.ablation_campaign PROPERTIES TIMEOUT 900)
    # The campaign's table and reliability diagrams from a hand-made ledger.
    add_test(NAME method.ablation_report COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/ablation_report_test.py)
    # The trainer started from a converted model (--init-weights), its learning rate ramped (--warmup).
    add_test(NAME method.init_weights
      COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/init_weights_test.py ${lasernet_pytest_build}
        --work ${CMAKE_CURRENT_BINARY_DIR}/init-weights)
  endif()
  add_test(NAME method.default_model_accuracy
    COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/default_model_accuracy_test.py::test_default_model_accuracy
      ${lasernet_pytest_build} --work ${CMAKE_CURRENT_BINARY_DIR}/default-model-accuracy)
  set_tests_properties(method.default_model_accuracy PROPERTIES ${LASERNET_LONG_TEST_PROPERTIES})
  # The accuracy file's 3-sweep subset, which an emulated cross build can afford: every build is
  # held to the x86-64 build's figures there.
  add_test(NAME method.default_model_accuracy_subset
    COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/default_model_accuracy_test.py::test_default_model_accuracy_subset
      ${lasernet_pytest_build} --work ${CMAKE_CURRENT_BINARY_DIR}/default-model-accuracy-subset)
  set_tests_properties(method.default_model_accuracy_subset PROPERTIES TIMEOUT 900)
  # bf16 against fp32 on the same held-out sweeps; skipped (77) where the CPU lacks bf16 dot products.
  # 98% of the detections matched (the issue's figure) and APs within 2.0 points: the script says
  # why the issue's 0.5 points is below what 60 sweeps resolve.
  add_test(NAME method.bf16_accuracy
    COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/low_precision_accuracy_test.py::test_bf16_accuracy
      ${lasernet_pytest_build} --work ${CMAKE_CURRENT_BINARY_DIR}/low-precision-accuracy)
  set_tests_properties(method.bf16_accuracy PROPERTIES SKIP_RETURN_CODE 77 ${LASERNET_LONG_TEST_PROPERTIES})
  # int8, calibrated by lasernet-quantize with its defaults on sweeps of their own, against fp32;
  # skipped (77) where the CPU lacks int8 dot products. 93% matched (the issue's 98% stays open,
  # docs/performance.md, "Low precision") and APs within 4.0 points: int8's 3 cm corner moves swing a
  # 60-sweep AP by 1.0-2.7 points (one standard deviation, the script says where measured) with no
  # bias on 600 sweeps.
  add_test(NAME method.int8_accuracy
    COMMAND ${lasernet_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/method/low_precision_accuracy_test.py::test_int8_accuracy
      ${lasernet_pytest_build} --work ${CMAKE_CURRENT_BINARY_DIR}/low-precision-accuracy)
  set_tests_properties(method.int8_accuracy PROPERTIES SKIP_RETURN_CODE 77 ${LASERNET_LONG_TEST_PROPERTIES})
endif()

# The slowest tests start first, slowest first as listed: ctest -j starts the costliest first, and
# a fresh build has no timings of its own yet, so otherwise they start last, in the order above,
# with the other core idle beside them once the short tests are done.
set(slow_test_cost 1000)
foreach(slow_test IN ITEMS parity.pytorch_reference parity.onnx_import tools.folder_run tools.hostile_inputs
                           python.pip_install method.ablation_campaign tools.folder_full_disk)
  if(TEST ${slow_test})
    set_tests_properties(${slow_test} PROPERTIES COST ${slow_test_cost})
  endif()
  math(EXPR slow_test_cost "${slow_test_cost} - 1")
endforeach()
