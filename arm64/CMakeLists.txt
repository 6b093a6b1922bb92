# The ROS-free core and its unit tests for aarch64 (make test-arm64):
#   cmake -S arm64 -B .arm64 -DCMAKE_TOOLCHAIN_FILE=arm64/aarch64-linux-gnu.cmake
#   cmake --build .arm64 && (cd .arm64 && ctest)
cmake_minimum_required(VERSION 3.16)
project(flock_slam_arm64 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
add_compile_options(-Wall -Wextra -ffp-contract=off)  # as the native build: no FMA contraction

get_filename_component(FLOCK_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/.." REALPATH)
include(${FLOCK_ROOT}/cmake/flock_core.cmake)

# The arm64 -dev packages are not co-installable with the native ones
# (installing libyaml-cpp-dev:arm64 removes libyaml-cpp-dev:amd64): their
# files are unpacked into a private sysroot (scripts/test_arm64.sh), the
# shared libraries' own arm64 dependencies are installed by apt (multiarch).
set(FLOCK_ARM64_SYSROOT "" CACHE PATH "the unpacked arm64 -dev packages")
if(NOT IS_DIRECTORY "${FLOCK_ARM64_SYSROOT}/usr/include/yaml-cpp")
  message(FATAL_ERROR "FLOCK_ARM64_SYSROOT (${FLOCK_ARM64_SYSROOT}) holds no arm64 yaml-cpp: run make test-arm64")
endif()
set(arm64_lib ${FLOCK_ARM64_SYSROOT}/usr/lib/aarch64-linux-gnu)
set(FLOCK_ARM64_LIBS)
foreach(lib yaml-cpp opencv_core opencv_imgproc opencv_features2d)
  find_library(ARM64_${lib} NAMES ${lib} PATHS ${arm64_lib} NO_DEFAULT_PATH REQUIRED)
  list(APPEND FLOCK_ARM64_LIBS ${ARM64_${lib}})
endforeach()
# Eigen and nlohmann-json are headers only, the same for every architecture:
# the native copies (nlohmann's through a folder of its own, not all of /usr/include).
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/host_headers)
file(CREATE_LINK /usr/include/nlohmann ${CMAKE_BINARY_DIR}/host_headers/nlohmann SYMBOLIC)
set(FLOCK_ARM64_INCLUDES /usr/include/eigen3 ${CMAKE_BINARY_DIR}/host_headers ${FLOCK_ARM64_SYSROOT}/usr/include ${FLOCK_ARM64_SYSROOT}/usr/include/opencv4
    ${FLOCK_ARM64_SYSROOT}/usr/include/aarch64-linux-gnu/opencv4)
# The libraries' own dependencies (libtbb, ...) from the multiarch directory.
add_link_options(-Wl,-rpath-link,/usr/lib/aarch64-linux-gnu)

list(TRANSFORM FLOCK_CORE_SOURCES PREPEND ${FLOCK_ROOT}/)
add_library(flock_slam_core ${FLOCK_CORE_SOURCES})
target_include_directories(flock_slam_core PUBLIC ${FLOCK_ROOT}/include)
target_include_directories(flock_slam_core SYSTEM PUBLIC ${FLOCK_ARM64_INCLUDES})
target_link_libraries(flock_slam_core PUBLIC ${FLOCK_ARM64_LIBS})

# GoogleTest from Debian's source package, built by the cross compiler.
set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
add_subdirectory(/usr/src/googletest ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)

# Each binary's GoogleTest XML (make test adds them to its results).
set(FLOCK_ARM64_RESULTS "${CMAKE_BINARY_DIR}/results" CACHE PATH "where the tests write their JUnit XML")
enable_testing()
foreach(entry ${FLOCK_CORE_TESTS})
  string(REPLACE ":" ";" entry "${entry}")
  list(GET entry 0 name)
  list(GET entry 1 source)
  add_executable(${name} ${FLOCK_ROOT}/${source})
  target_include_directories(${name} PRIVATE ${FLOCK_ROOT}/test)
  target_link_libraries(${name} flock_slam_core gtest_main)
  target_compile_definitions(${name} PRIVATE FLOCK_SOURCE_DIR="${FLOCK_ROOT}"
                             FLOCK_DATASETS_DIR="${FLOCK_ROOT}/../shared/datasets")
  add_test(NAME ${name} COMMAND ${name} --gtest_output=xml:${FLOCK_ARM64_RESULTS}/arm64-${name}.xml
           WORKING_DIRECTORY ${FLOCK_ROOT})
endforeach()
