# One GoogleTest binary per part of softpick (tests/<part>/*.cpp), sharing the
# helpers in tests/support/. Tests are discovered individually so ctest -j runs
# them in parallel. Long soak and fuzz runs carry the label "long" and are
# excluded from the default suite (ctest -LE long).
include(GoogleTest)

file(GLOB SOFTPICK_TEST_SUPPORT CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/support/*.cpp)
add_library(softpick_test_support STATIC ${SOFTPICK_TEST_SUPPORT} ${CMAKE_CURRENT_SOURCE_DIR}/support/empty.cpp)
target_include_directories(softpick_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(softpick_test_support PUBLIC softpick::vision GTest::gtest GTest::gmock)
target_compile_definitions(softpick_test_support PUBLIC
  SOFTPICK_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  SOFTPICK_BINARY_DIR="${PROJECT_BINARY_DIR}"
  SOFTPICK_CLI="$<TARGET_FILE:softpick>")

file(GLOB SOFTPICK_TEST_PARTS LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(part IN LISTS SOFTPICK_TEST_PARTS)
  if(NOT IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${part} OR part STREQUAL "support"
     OR part STREQUAL "bench" OR part STREQUAL "data")
    continue()
  endif()
  file(GLOB part_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/*.cpp)
  if(NOT part_sources)
    continue()
  endif()
  set(target softpick_tests_${part})
  add_executable(${target} ${part_sources})
  # A part's tests link only that part, so a half-built part elsewhere never
  # stops them from building.
  if(TARGET softpick_${part})
    set(part_lib softpick_${part})
  else()
    set(part_lib softpick_all)
  endif()
  target_link_libraries(${target} PRIVATE ${part_lib} softpick_test_support GTest::gtest_main softpick_warnings)
  if(part STREQUAL "cell")
    # The cell's end-to-end and fault tests run it on the simulated cell, built
    # by the composition root, as the programs do.
    target_link_libraries(${target} PRIVATE softpick_bringup)
  endif()
  if(part STREQUAL "cli")
    add_dependencies(${target} softpick)  # these tests run the CLI binary
    if(TARGET softpick-sim)
      # test_cli_sim_external.cpp runs softpick against softpick-sim, two processes.
      add_dependencies(${target} softpick-sim)
      target_compile_definitions(${target} PRIVATE SOFTPICK_SIM_CLI="$<TARGET_FILE:softpick-sim>")
    endif()
  endif()
  if(part STREQUAL "sim" AND TARGET softpick-sim)
    add_dependencies(${target} softpick-sim)  # test_sim_cli.cpp runs the simulator binary
    target_compile_definitions(${target} PRIVATE SOFTPICK_SIM_CLI="$<TARGET_FILE:softpick-sim>")
  endif()
  # Suites named Long* (the fault campaign, the soak) are one ctest test per
  # binary, labelled "long", outside the default suite.
  gtest_discover_tests(${target} WORKING_DIRECTORY ${PROJECT_BINARY_DIR} DISCOVERY_TIMEOUT 60
                       TEST_FILTER "-Long*" PROPERTIES TIMEOUT 300)
  add_test(NAME ${part}.long COMMAND ${target} --gtest_filter=Long* WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
  set_tests_properties(${part}.long PROPERTIES LABELS long TIMEOUT 7200)
endforeach()

# The calibration wizard is driven through a real pseudo-terminal (forkpty, libutil).
if(TARGET softpick_tests_cli)
  target_link_libraries(softpick_tests_cli PRIVATE util)
endif()

# The part-graph rule (cmake/PartGraph.cmake) is itself tested: a miniature
# graph configures cleanly, and fails to configure once a forbidden dependency
# is added through an intermediate part.
foreach(variant IN ITEMS clean violating)
  set(flag OFF)
  if(variant STREQUAL "violating")
    set(flag ON)
  endif()
  add_test(NAME PartGraph.${variant}
           COMMAND ${CMAKE_COMMAND} -S ${CMAKE_CURRENT_SOURCE_DIR}/cmake/part_graph
                   -B ${CMAKE_CURRENT_BINARY_DIR}/part_graph_${variant}
                   -DSOFTPICK_SOURCE_DIR=${PROJECT_SOURCE_DIR} -DVIOLATE=${flag})
  set_tests_properties(PartGraph.${variant} PROPERTIES TIMEOUT 60)
endforeach()
set_tests_properties(PartGraph.violating PROPERTIES
  PASS_REGULAR_EXPRESSION "part graph: part_cell links part_sim \\(test rule\\)")
