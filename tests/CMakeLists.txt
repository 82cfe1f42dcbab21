# One GoogleTest binary for all unit tests (linking VTK once), each test registered with
# ctest by gtest_discover_tests; command-line tests are shell scripts under tests/cli.
include(GoogleTest)
file(GLOB_RECURSE unit_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cpp)
add_executable(hand_tests ${unit_srcs})
target_link_libraries(hand_tests PRIVATE hand::core GTest::gtest GTest::gtest_main
  nlohmann_json::nlohmann_json ZLIB::ZLIB
  PkgConfig::OIIO  # volume tests write 16-bit TIFF slice stacks as fixtures
  Ceres::ceres)    # the rig-fit tests check the Ceres cost functors' Jacobians
# lib/rig: the rig-fit cost functors' private header.
target_include_directories(hand_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/unit
  ${PROJECT_SOURCE_DIR}/lib/rig)
target_compile_definitions(hand_tests PRIVATE
  HAND_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
  HAND_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
hand_warnings(hand_tests)
gtest_discover_tests(hand_tests DISCOVERY_TIMEOUT 60
  PROPERTIES ENVIRONMENT "HAND_SHARE=${PROJECT_SOURCE_DIR}/share")

# Command-line tests: tests/cli/NAME.sh BIN_DIR WORK_DIR SOURCE_DIR
file(GLOB cli_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.sh)
foreach(script ${cli_tests})
  get_filename_component(name ${script} NAME_WE)
  if(name STREQUAL "common")
    continue()
  endif()
  add_test(NAME cli.${name}
    COMMAND bash ${script} ${PROJECT_BINARY_DIR}/bin ${CMAKE_CURRENT_BINARY_DIR}/cli_work/${name}
            ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli.${name} PROPERTIES ENVIRONMENT "HAND_SHARE=${PROJECT_SOURCE_DIR}/share"
    TIMEOUT 600)
endforeach()

# Benchmarks (scripts/bench.sh runs them; ctest does not).
file(GLOB bench_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/bench_*.cpp)
foreach(src ${bench_srcs})
  get_filename_component(name ${src} NAME_WE)
  add_executable(hand_${name} ${src})
  target_link_libraries(hand_${name} PRIVATE hand::core)
  # The rig benchmark builds the phantom's truth rig and poses (private headers).
  target_include_directories(hand_${name} PRIVATE ${PROJECT_SOURCE_DIR}/lib/phantom
    ${CMAKE_CURRENT_SOURCE_DIR}/unit)  # surface_jitter.h
  target_compile_definitions(hand_${name} PRIVATE HAND_BENCH_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
  hand_warnings(hand_${name})
  set_target_properties(hand_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endforeach()

# Phantom-based tests: hphantom writes one small subject as a ctest fixture; the tests in
# tests/phantom read it (and use the phantom module's private headers for unit checks).
set(HAND_FIXTURE_SUBJECT ${CMAKE_CURRENT_BINARY_DIR}/fixture/subject)
add_test(NAME fixture.phantom
  COMMAND hphantom ${HAND_FIXTURE_SUBJECT} --force --quiet --voxel 0.8 --poses 3
          --skin-facet 1.0 --truth-skin-facet 1.5)
set_tests_properties(fixture.phantom PROPERTIES FIXTURES_SETUP phantom TIMEOUT 1200
  ENVIRONMENT "HAND_SHARE=${PROJECT_SOURCE_DIR}/share")
# The paper's 0.5 mm voxels, default noise and bias, neutral and fist: for accuracy targets.
# Both subjects set up the one fixture "phantom" (a list would not survive gtest_discover_tests).
set(HAND_FIXTURE_SUBJECT05 ${CMAKE_CURRENT_BINARY_DIR}/fixture/subject05)
add_test(NAME fixture.phantom05
  COMMAND hphantom ${HAND_FIXTURE_SUBJECT05} --force --quiet --voxel 0.5 --poses 2
          --skin-facet 1.5 --truth-skin-facet 3)
# It also sets up fixture "phantom", so that the phantom tests (which read both subjects)
# need to require only that one: gtest_discover_tests splits a list-valued property
# ("phantom;phantom05") into separate arguments and loses the properties after it.
set_tests_properties(fixture.phantom05 PROPERTIES FIXTURES_SETUP "phantom;phantom05" TIMEOUT 1200
  ENVIRONMENT "HAND_SHARE=${PROJECT_SOURCE_DIR}/share")
# hphantom --bones on the MyoHand meshes when ../shared/data holds them (else nothing: the
# tests that read this subject skip). It sets up "phantom" as well, for the reason above.
set(HAND_DATA_DIR ${PROJECT_SOURCE_DIR}/../shared/data)
set(HAND_FIXTURE_BONES_SUBJECT ${CMAKE_CURRENT_BINARY_DIR}/fixture/subject_bones)
add_test(NAME fixture.phantom_bones
  COMMAND bash -c "if [ -f \"$1/myohand/placement.json\" ]; then exec \"$2\" \"$3\" --bones \"$1/myohand\" --force --quiet --voxel 1 --poses 3 --no-pictures --skin-facet 1.5 --truth-skin-facet 3; else rm -rf \"$3\"; fi"
          fixture ${HAND_DATA_DIR} $<TARGET_FILE:hphantom> ${HAND_FIXTURE_BONES_SUBJECT})
set_tests_properties(fixture.phantom_bones PROPERTIES FIXTURES_SETUP "phantom;phantom_bones" TIMEOUT 1200
  ENVIRONMENT "HAND_SHARE=${PROJECT_SOURCE_DIR}/share")
set_tests_properties(cli.htet PROPERTIES FIXTURES_REQUIRED phantom ENVIRONMENT
  "HAND_SHARE=${PROJECT_SOURCE_DIR}/share;HAND_FIXTURE_SUBJECT=${HAND_FIXTURE_SUBJECT};HAND_FIXTURE_BONES_SUBJECT=${HAND_FIXTURE_BONES_SUBJECT}")
# Command-line tests that read the phantom fixture subject.
set_tests_properties(cli.hsim cli.hsim_fist PROPERTIES FIXTURES_REQUIRED phantom TIMEOUT 900
  ENVIRONMENT "HAND_SHARE=${PROJECT_SOURCE_DIR}/share;HAND_FIXTURE_SUBJECT=${HAND_FIXTURE_SUBJECT}")
# The bad-input catalogue: one test per case_NAME of tests/bad_input/catalogue.sh (README's table).
set(hand_catalogue ${CMAKE_CURRENT_SOURCE_DIR}/bad_input/catalogue.sh)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${hand_catalogue})
file(STRINGS ${hand_catalogue} hand_cases REGEX "^case_[a-z0-9_]+\\(\\)")
foreach(line ${hand_cases})
  string(REGEX REPLACE "^case_([a-z0-9_]+).*" "\\1" case ${line})
  add_test(NAME bad_input.${case}
    COMMAND bash ${hand_catalogue} ${case} ${PROJECT_BINARY_DIR}/bin ${CMAKE_CURRENT_BINARY_DIR}/bad_input/${case}
            ${PROJECT_SOURCE_DIR})
  set_tests_properties(bad_input.${case} PROPERTIES FIXTURES_REQUIRED phantom SKIP_RETURN_CODE 77 TIMEOUT 300
    ENVIRONMENT "HAND_SHARE=${PROJECT_SOURCE_DIR}/share;HAND_FIXTURE_SUBJECT=${HAND_FIXTURE_SUBJECT}")
endforeach()
# 3D Slicer's NRRD and .seg.nrrd against SimpleITK: skipped (exit 77) where it cannot be installed.
set_tests_properties(cli.slicer PROPERTIES FIXTURES_REQUIRED phantom SKIP_RETURN_CODE 77
  ENVIRONMENT "HAND_SHARE=${PROJECT_SOURCE_DIR}/share;HAND_FIXTURE_SUBJECT=${HAND_FIXTURE_SUBJECT}")
# Makes its own phantom (hphantom --spread 8 at 2 mm) and solves one opposition frame.
set_tests_properties(cli.hsim_opposition PROPERTIES TIMEOUT 900)
# hview renders: under xvfb-run, skipped (exit 77) where it is not installed.
set_tests_properties(cli.hview PROPERTIES FIXTURES_REQUIRED phantom SKIP_RETURN_CODE 77 TIMEOUT 600
  ENVIRONMENT "HAND_SHARE=${PROJECT_SOURCE_DIR}/share;HAND_FIXTURE_SUBJECT=${HAND_FIXTURE_SUBJECT}")
add_executable(hand_view_tests ${CMAKE_CURRENT_SOURCE_DIR}/view/test_render.cpp)
target_link_libraries(hand_view_tests PRIVATE hand::core GTest::gtest GTest::gtest_main)
target_include_directories(hand_view_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/unit)
hand_warnings(hand_view_tests)
add_test(NAME view.render COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/view/run.sh $<TARGET_FILE:hand_view_tests>)
set_tests_properties(view.render PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300
  ENVIRONMENT "HAND_SHARE=${PROJECT_SOURCE_DIR}/share")
set_tests_properties(cli.hrig_motion cli.hreg_subject cli.pipeline_make PROPERTIES FIXTURES_REQUIRED phantom
  ENVIRONMENT "HAND_SHARE=${PROJECT_SOURCE_DIR}/share;HAND_FIXTURE_SUBJECT=${HAND_FIXTURE_SUBJECT}")
# The Slurm test starts its own single-node Slurm; it skips (77) where Slurm is missing.
set_tests_properties(cli.pipeline_slurm PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900)
file(GLOB phantom_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/phantom/*.cpp)
add_executable(hand_phantom_tests ${phantom_srcs})
target_link_libraries(hand_phantom_tests PRIVATE hand::core GTest::gtest GTest::gtest_main
  nlohmann_json::nlohmann_json TBB::tbb)
target_include_directories(hand_phantom_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/unit
  ${PROJECT_SOURCE_DIR}/lib/phantom)
target_compile_definitions(hand_phantom_tests PRIVATE
  HAND_FIXTURE_SUBJECT="${HAND_FIXTURE_SUBJECT}"
  HAND_FIXTURE_SUBJECT05="${HAND_FIXTURE_SUBJECT05}"
  HAND_FIXTURE_BONES_SUBJECT="${HAND_FIXTURE_BONES_SUBJECT}"
  HAND_TEST_DATA_DIR="${HAND_DATA_DIR}")
hand_warnings(hand_phantom_tests)
gtest_discover_tests(hand_phantom_tests DISCOVERY_TIMEOUT 60
  PROPERTIES FIXTURES_REQUIRED phantom ENVIRONMENT "HAND_SHARE=${PROJECT_SOURCE_DIR}/share"
  TIMEOUT 900)
