find_package(GTest REQUIRED)
include(GoogleTest)

# Real data recorded by others lives beside the checkout; tests read it in place.
get_filename_component(COLRIO_SHARED_DATA ${PROJECT_SOURCE_DIR}/../shared/data ABSOLUTE)

# One gtest executable per directory under unit/: colrio_<dir>_tests, linked against colrio_core.
file(GLOB unit_dirs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/unit/*)
foreach(dir ${unit_dirs})
  if(IS_DIRECTORY ${dir})
    get_filename_component(name ${dir} NAME)
    file(GLOB sources CONFIGURE_DEPENDS ${dir}/*.cpp)
    if(sources)
      add_executable(colrio_${name}_tests ${sources})
      target_link_libraries(colrio_${name}_tests PRIVATE colrio_core GTest::gtest_main)
      target_compile_definitions(colrio_${name}_tests PRIVATE
        COLRIO_SHARED_DATA="${COLRIO_SHARED_DATA}" COLRIO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
      colrio_warnings(colrio_${name}_tests)
      gtest_discover_tests(colrio_${name}_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)
    endif()
  endif()
endforeach()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/integration/CMakeLists.txt)
  add_subdirectory(integration)
endif()
add_subdirectory(bench)
