# colrio_bench: sub-commands are the *.cpp files here, each registering itself (bench_command.hpp).
# Solvers only the benches use, kept out of core (a library, so that their unit tests in
# colrio_backend_tests link them too): planar/, the native 2D pose-graph solver of `colrio_bench
# pgo`, rotation_prefilter/, GNC on the rotation relaxation that `colrio_bench pgo --rotation-prefilter`
# runs before the server's solve, and ranging/, the joint ranging solve of a PyFG file for
# `colrio_bench ranging`, and the statistics of real UWB ranges for `colrio_bench uwb`.
find_package(benchmark QUIET)
add_library(colrio_bench_solvers STATIC planar/planar_pose_graph.cpp planar/planar_solver.cpp ranging/pyfg_ranging.cpp
            ranging/murp_ranges.cpp rotation_prefilter/rotation_prefilter.cpp)
target_include_directories(colrio_bench_solvers PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(colrio_bench_solvers PUBLIC colrio_backend colrio_io colrio_eval)
colrio_warnings(colrio_bench_solvers)

file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(colrio_bench ${sources})
target_link_libraries(colrio_bench PRIVATE colrio_core colrio_bench_solvers CLI11::CLI11 nlohmann_json::nlohmann_json
                      pcl_kdtree nanoflann::nanoflann)  # `gicp --kdtree` (kdtree_compare.cpp) compares them with ours
target_link_libraries(colrio_bench PRIVATE colrio_robot)  # `vlp16 --udp`: robot_node's Vlp16UdpSource
if(benchmark_FOUND)
  target_link_libraries(colrio_bench PRIVATE benchmark::benchmark)
endif()
colrio_warnings(colrio_bench)
