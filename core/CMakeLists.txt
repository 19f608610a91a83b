# core: the DDS-free library shared by robot_node, central_server, the tools and the tests.
# Each sub-module is a small static library with a narrow public header set under
# <module>/include/colrio/<module>/. colrio_core links them all for the executables.

# colrio_module(NAME [DEPS target...]), called from core/NAME/CMakeLists.txt: a static library
# colrio_NAME built from src/*.cpp, with include/ public.
function(colrio_module name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
  if(NOT sources)  # header-only so far
    add_library(colrio_${name} INTERFACE)
    target_include_directories(colrio_${name} INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
    target_link_libraries(colrio_${name} INTERFACE Eigen3::Eigen ${ARG_DEPS})
    return()
  endif()
  add_library(colrio_${name} STATIC ${sources})
  target_include_directories(colrio_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(colrio_${name} PUBLIC Eigen3::Eigen ${ARG_DEPS})
  colrio_warnings(colrio_${name})
endfunction()

# A module may use those listed before it.
set(COLRIO_CORE_MODULES)
foreach(module geometry io bag eval codec sim imu lidar registration odometry place backend)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
    list(APPEND COLRIO_CORE_MODULES colrio_${module})
  endif()
endforeach()

add_library(colrio_core INTERFACE)
target_link_libraries(colrio_core INTERFACE ${COLRIO_CORE_MODULES})

# PCL interop (pcl::PointCloud conversions, maps written through pcl::io), for users who embed the
# library: outside colrio_core, so that only what links colrio_pcl_interop loads PCL's io and VTK.
add_subdirectory(pcl_interop)
