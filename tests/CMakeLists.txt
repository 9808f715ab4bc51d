find_package(GTest REQUIRED)
include(GoogleTest)
find_program(HYPLAN_CCX ccx)

# One GoogleTest executable per module (tests/<module>/test_*.cpp), so a module's tests link once.
foreach(m ${HYPLAN_MODULES})
  file(GLOB _tests CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${m}/test_*.cpp")
  if(_tests)
    add_executable(test_${m} ${_tests})
    target_link_libraries(test_${m} PRIVATE hyplan GTest::gtest_main nlohmann_json::nlohmann_json)
    target_include_directories(test_${m} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
    target_compile_definitions(test_${m} PRIVATE
      HYPLAN_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
      HYPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
      HYPLAN_CLI="$<TARGET_FILE:hyplan_cli>"
      HYPLAN_CCX="${HYPLAN_CCX}")
    target_compile_options(test_${m} PRIVATE -Wall -Wextra)
    add_dependencies(test_${m} hyplan_cli)
    if(m STREQUAL "linalg")  # the supernodal kernel is compared with CHOLMOD's own factor
      target_link_libraries(test_${m} PRIVATE CHOLMOD::CHOLMOD)
    endif()
    if(HYPLAN_PCH)  # one precompiled header for all the module executables (same flags)
      if(NOT _test_pch_owner)
        set(_test_pch_owner test_${m})
        target_precompile_headers(test_${m} PRIVATE ${HYPLAN_PCH_HEADERS}
          <gtest/gtest.h> <nlohmann/json.hpp> <filesystem> <fstream> <random> <sstream>)
      else()
        target_precompile_headers(test_${m} REUSE_FROM ${_test_pch_owner})
      endif()
    endif()
    gtest_discover_tests(test_${m} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  endif()
endforeach()

# An outside project finds the installed hyplan with find_package and links hyplan::hyplan.
add_test(NAME install.find_package_consumer
  COMMAND ${CMAKE_COMMAND}
    -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBINARY_DIR=${CMAKE_BINARY_DIR}
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_consumer
    -DGENERATOR=${CMAKE_GENERATOR}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/install/run_consumer_test.cmake)
set_tests_properties(install.find_package_consumer PROPERTIES TIMEOUT 600)

# Heap allocations per frame: replaces malloc for its whole process, so not with sanitizers.
if(NOT HYPLAN_SANITIZE AND NOT HYPLAN_FUZZ)
  add_executable(test_alloc alloc/test_frame_allocations.cpp)
  target_link_libraries(test_alloc PRIVATE hyplan GTest::gtest_main)
  target_compile_definitions(test_alloc PRIVATE HYPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_compile_options(test_alloc PRIVATE -Wall -Wextra)
  gtest_discover_tests(test_alloc DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endif()
