# Command-line tools around core (no DDS): one executable per colrio_*.cpp here.
file(GLOB tools CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/colrio_*.cpp)
foreach(src ${tools})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE colrio_core CLI11::CLI11 nlohmann_json::nlohmann_json)
  colrio_warnings(${name})
endforeach()
