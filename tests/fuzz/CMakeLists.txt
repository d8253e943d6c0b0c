# libFuzzer targets for everything softpick parses from outside input.
#
# Configure (clang only; a separate build folder, never build/):
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DSOFTPICK_FUZZ=ON -DSOFTPICK_WERROR=ON
#   cmake --build build-fuzz -j2 --target softpick_fuzz_all
# Run one target (seed corpus copied to a scratch folder so the repo's corpus stays small):
#   build-fuzz/tests/fuzz/fuzz_rtde_client -dict=tests/fuzz/rtde.dict WORK_DIR tests/fuzz/corpus/rtde_client
# or everything, one target after another, with a summary table:
#   tools/fuzz [SECONDS]        (default 30 s per target; exits non-zero on any finding)
#
# Targets (tests/fuzz/targets/fuzz_<name>.cpp; they live one folder down so that
# tests/CMakeLists.txt, which turns every tests/<part>/*.cpp into a GoogleTest
# binary, never picks them up in the default build):
#   rtde_client   controller -> client packets: framing, version replies, controller
#                 version, text messages (v1/v2), setup replies, data packages against
#                 the recipe the packets set up (arm/rtde/protocol.cpp, variables.cpp)
#   rtde_server   client -> controller requests through the simulated controller's own
#                 request handling (sim/rtde_session.cpp, which rtde_server.cpp's sessions run)
#   modbus        UR robot-state and contract registers -> ArmState (arm/modbus)
#   cell_config   the cell config YAML (config/cell_config.cpp, yaml_reader.cpp)
#   calibration   intrinsics (OpenCV / ROS), hand-eye, stereo and hand-stereo files
#   pose_file     robot pose files (calib/pose_file.cpp)
#   frames_csv    a recording's frames.csv (camera/recorded_camera.cpp)
#
# Every part library is compiled with coverage instrumentation + ASan + UBSan here
# (-fsanitize=fuzzer-no-link,address,undefined); nothing of this applies when
# SOFTPICK_FUZZ is OFF. The GoogleTest binaries (tests/<part>/) still configure in
# this folder and link the instrumented libraries, so the regression tests for the
# fuzz findings (tests/*/test_fuzz_regressions.cpp) can be run under the sanitizers:
#   cmake --build build-fuzz -j2 --target softpick_tests_config && build-fuzz/tests/softpick_tests_config --gtest_filter='FuzzRegression*'
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "SOFTPICK_FUZZ needs clang (libFuzzer): configure with CC=clang CXX=clang++")
endif()

set(SOFTPICK_FUZZ_LIB_FLAGS -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
set(SOFTPICK_FUZZ_TARGET_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)

foreach(part IN ITEMS core net vision calib camera arm gripper config monitor cell sim bringup)
  if(TARGET softpick_${part})
    get_target_property(kind softpick_${part} TYPE)
    if(NOT kind STREQUAL "INTERFACE_LIBRARY")
      target_compile_options(softpick_${part} PRIVATE ${SOFTPICK_FUZZ_LIB_FLAGS})
      # Whatever links an instrumented library needs the sanitizer runtimes.
      target_link_options(softpick_${part} INTERFACE -fsanitize=address,undefined)
    endif()
  endif()
endforeach()

add_custom_target(softpick_fuzz_all)
function(softpick_fuzz_target name)
  cmake_parse_arguments(F "" "" "LIBS" ${ARGN})
  add_executable(fuzz_${name} ${CMAKE_CURRENT_SOURCE_DIR}/targets/fuzz_${name}.cpp)
  target_include_directories(fuzz_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/targets ${PROJECT_SOURCE_DIR}/src)
  target_compile_options(fuzz_${name} PRIVATE ${SOFTPICK_FUZZ_TARGET_FLAGS})
  target_link_options(fuzz_${name} PRIVATE ${SOFTPICK_FUZZ_TARGET_FLAGS})
  target_link_libraries(fuzz_${name} PRIVATE ${F_LIBS} softpick_warnings)
  add_dependencies(softpick_fuzz_all fuzz_${name})
endfunction()

softpick_fuzz_target(rtde_client LIBS softpick::arm)
softpick_fuzz_target(rtde_server LIBS softpick::arm)
# The handler is compiled into the target rather than linking softpick::sim: it
# needs only the arm part, and the whole simulator (renderer, camera, ...) would be
# instrumented and built here for one file.
target_sources(fuzz_rtde_server PRIVATE ${PROJECT_SOURCE_DIR}/src/sim/rtde_session.cpp)
softpick_fuzz_target(modbus LIBS softpick::arm)
softpick_fuzz_target(cell_config LIBS softpick::config)
softpick_fuzz_target(calibration LIBS softpick::calib)
softpick_fuzz_target(pose_file LIBS softpick::calib)
softpick_fuzz_target(frames_csv LIBS softpick::camera)

# The regression tests of the fuzz findings (tests/<part>/test_fuzz_regressions.cpp;
# the default build runs them in each part's GoogleTest binary), built here into one
# binary against the instrumented libraries, so they also run under ASan + UBSan
# with clang even where another test file of the part does not build with clang:
#   cmake --build build-fuzz -j2 --target softpick_fuzz_regressions && build-fuzz/tests/fuzz/softpick_fuzz_regressions
if(TARGET GTest::gtest_main AND TARGET softpick_test_support)
  file(GLOB SOFTPICK_FUZZ_REGRESSIONS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/*/test_fuzz_regressions.cpp)
  if(SOFTPICK_FUZZ_REGRESSIONS)
    add_executable(softpick_fuzz_regressions ${SOFTPICK_FUZZ_REGRESSIONS})
    target_link_libraries(softpick_fuzz_regressions PRIVATE softpick::config softpick::calib softpick::camera
                          softpick::arm softpick_test_support GTest::gtest_main softpick_warnings)
  endif()
endif()
