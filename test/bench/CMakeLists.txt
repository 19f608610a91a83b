# colrio_bench: sub-commands are the *.cpp files here, each registering itself (bench_command.hpp).
find_package(benchmark QUIET)
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(colrio_bench ${sources})
target_link_libraries(colrio_bench PRIVATE colrio_core CLI11::CLI11 nlohmann_json::nlohmann_json)
if(benchmark_FOUND)
  target_link_libraries(colrio_bench PRIVATE benchmark::benchmark)
endif()
colrio_warnings(colrio_bench)
