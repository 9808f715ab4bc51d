cmake_minimum_required(VERSION 3.25)
project(hyplan VERSION 0.1.0 LANGUAGES CXX
  DESCRIPTION "Planning of soft-rigid hybrid arms in contact with compliant tissue (transrectal biopsy)")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
option(BUILD_SHARED_LIBS "Build hyplan as a shared library" ON)
option(HYPLAN_BUILD_TESTS "Build the GoogleTest suite" ON)
option(HYPLAN_BUILD_BENCHMARKS "Build the Google Benchmark micro-benchmarks" ON)

option(HYPLAN_PCH "Precompile the heavy outside headers (Eigen, GoogleTest, JSON, CLI11) once per target kind" ON)

option(HYPLAN_SANITIZE "Build everything with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(HYPLAN_FUZZ "Build the libFuzzer targets of tests/fuzz (needs clang; implies the sanitizers)" OFF)

# The sanitizers of HYPLAN_SANITIZE / HYPLAN_FUZZ. "undefined" alone is for the mesh fuzz target:
# assimp's OBJ reader fills a 16 MiB buffer per file, which ASan's allocator makes ~10× slower
# (docs/hardening.md).
set(HYPLAN_SANITIZERS "address,undefined" CACHE STRING "sanitizers of HYPLAN_SANITIZE/HYPLAN_FUZZ")

# --- sanitizers and fuzzing (docs/hardening.md) -----------------------------------------------
if(HYPLAN_SANITIZE OR HYPLAN_FUZZ)
  add_compile_options(-fsanitize=${HYPLAN_SANITIZERS} -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=${HYPLAN_SANITIZERS})
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # gcc 12 + ASan: false -Wmaybe-uninitialized inside <regex>'s std::function (libstdc++ headers)
    add_compile_options(-Wno-maybe-uninitialized)
  endif()
endif()
if(HYPLAN_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "HYPLAN_FUZZ needs clang: CXX=clang++ cmake -S . -B build-fuzz -DHYPLAN_FUZZ=ON")
  endif()
  # the library gets the coverage instrumentation; only the fuzz targets link libFuzzer's main
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# --- dependencies (the design card: Eigen, SuiteSparse, urdfdom, assimp, NLopt) -----------------
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(CHOLMOD REQUIRED)
find_package(urdfdom REQUIRED)
find_package(assimp REQUIRED)
find_package(NLopt REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)

# --- the library ----------------------------------------------------------------------------
set(HYPLAN_MODULES core linalg fem kinematics mapping model collision constraint qp planning scene io)
set(HYPLAN_SOURCES "")
foreach(m ${HYPLAN_MODULES})
  file(GLOB _src CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/${m}/*.cpp")
  list(APPEND HYPLAN_SOURCES ${_src})
endforeach()
add_library(hyplan ${HYPLAN_SOURCES})
add_library(hyplan::hyplan ALIAS hyplan)
target_include_directories(hyplan PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(hyplan PUBLIC cxx_std_20)
target_link_libraries(hyplan
  PUBLIC Eigen3::Eigen
  PRIVATE CHOLMOD::CHOLMOD ${urdfdom_LIBRARIES} assimp::assimp NLopt::nlopt yaml-cpp
          nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
target_include_directories(hyplan SYSTEM PRIVATE ${urdfdom_INCLUDE_DIRS})
target_compile_options(hyplan PRIVATE -Wall -Wextra)
# polar_rotation and its four-lane AVX2 twin must round alike, and so must
# closest_point_on_triangle and the collision query's four-lane leaf kernel: no fused
# multiply-adds in either (the default -ffp-contract=fast would fuse the scalar ones under
# -march=native)
set_source_files_properties(src/fem/corotational_hex.cpp src/collision/closest_point.cpp
                            src/collision/triangle_bvh.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
# Precompiled headers: only outside headers that every build needs anyway. They hide a missing
# #include of them in a hyplan source; the sanitized build (scripts/test_sanitized.sh) has them
# off, but as a unity build it checks only the first source of each batch of 8 alone.
set(HYPLAN_PCH_HEADERS <Eigen/Dense> <Eigen/SparseCore> <algorithm> <cmath> <memory> <string> <vector>)
if(HYPLAN_PCH)
  target_precompile_headers(hyplan PRIVATE ${HYPLAN_PCH_HEADERS})
endif()
set_target_properties(hyplan PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})

# --- the CLI ---------------------------------------------------------------------------------
file(GLOB HYPLAN_APP_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/apps/hyplan/*.cpp")
add_executable(hyplan_cli ${HYPLAN_APP_SOURCES})
set_target_properties(hyplan_cli PROPERTIES OUTPUT_NAME hyplan
  RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}"
  INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
target_link_libraries(hyplan_cli PRIVATE hyplan CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_options(hyplan_cli PRIVATE -Wall -Wextra)
if(HYPLAN_PCH)
  target_precompile_headers(hyplan_cli PRIVATE ${HYPLAN_PCH_HEADERS} <CLI/CLI.hpp> <nlohmann/json.hpp>)
endif()

# --- install and package config --------------------------------------------------------------
install(TARGETS hyplan EXPORT hyplanTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS hyplan_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/hyplan DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT hyplanTargets NAMESPACE hyplan::
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/hyplan)
configure_package_config_file(cmake/hyplanConfig.cmake.in
  "${CMAKE_CURRENT_BINARY_DIR}/hyplanConfig.cmake"
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/hyplan)
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/hyplanConfigVersion.cmake"
  COMPATIBILITY SameMajorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/hyplanConfig.cmake"
  "${CMAKE_CURRENT_BINARY_DIR}/hyplanConfigVersion.cmake"
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/hyplan)

# --- tests and benchmarks --------------------------------------------------------------------
if(HYPLAN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(HYPLAN_BUILD_BENCHMARKS)
  add_subdirectory(tests/bench)
endif()
if(HYPLAN_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
