# libFuzzer targets, one per input reader (docs/hardening.md). Built only with -DHYPLAN_FUZZ=ON and clang.
# They link a static library of the reader sources alone (not the whole of hyplan), so a fuzz build
# takes minutes rather than the full library's build time.
set(_src "${PROJECT_SOURCE_DIR}/src")
file(GLOB _deps CONFIGURE_DEPENDS "${_src}/core/*.cpp" "${_src}/linalg/*.cpp" "${_src}/fem/*.cpp")
add_library(hyplan_readers STATIC ${_deps}
  ${_src}/io/mesh_io.cpp ${_src}/io/fem_case_io.cpp ${_src}/kinematics/serial_chain.cpp
  ${_src}/qp/qp_problem_io.cpp ${_src}/scene/scene_io.cpp ${_src}/scene/scene.cpp
  ${_src}/constraint/lcp_io.cpp ${_src}/scene/markups.cpp ${_src}/scene/image_frame.cpp
  ${_src}/planning/trajectory_io.cpp)
target_include_directories(hyplan_readers PUBLIC "${PROJECT_SOURCE_DIR}/include")
target_include_directories(hyplan_readers SYSTEM PRIVATE ${urdfdom_INCLUDE_DIRS})
target_link_libraries(hyplan_readers
  PUBLIC Eigen3::Eigen CHOLMOD::CHOLMOD ${urdfdom_LIBRARIES} assimp::assimp NLopt::nlopt yaml-cpp
         nlohmann_json::nlohmann_json)
target_compile_options(hyplan_readers PRIVATE -Wall -Wextra)

file(GLOB _fuzzers CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp")
foreach(f ${_fuzzers})
  get_filename_component(name ${f} NAME_WE)
  add_executable(${name} ${f})
  target_link_libraries(${name} PRIVATE hyplan_readers)
  target_compile_definitions(${name} PRIVATE HYPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_compile_options(${name} PRIVATE -Wall -Wextra -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/fuzz")
  list(APPEND _fuzz_targets ${name})
endforeach()
add_custom_target(fuzz_all DEPENDS ${_fuzz_targets})
