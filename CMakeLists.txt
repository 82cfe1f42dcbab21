cmake_minimum_required(VERSION 3.22)
project(mrihand VERSION 0.1.0 LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(HAND_BUILD_TESTS "Build the GoogleTest unit tests and command-line tests" ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(HandDependencies)
include(HandHelpers)

# Where the tools find share/ (default skeleton, colour tables) when run from the build tree.
set(HAND_SHARE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/share)

add_subdirectory(lib)
add_subdirectory(apps)
if(HAND_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
