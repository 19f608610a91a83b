# Fuzz targets (libFuzzer), built only with -DCOLRIO_FUZZ=ON and clang: see README.md here.
option(COLRIO_FUZZ "Build the libFuzzer targets in test/fuzz (needs clang)" OFF)
if(NOT COLRIO_FUZZ)
  return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "COLRIO_FUZZ=ON needs clang for libFuzzer: configure with -DCMAKE_CXX_COMPILER=clang++")
endif()

# The codec sources are compiled again into the fuzzer, instrumented for coverage and with ASan
# and UBSan; the libraries of the normal build stay uninstrumented.
set(fuzz_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
file(GLOB codec_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/core/codec/src/*.cpp)
add_executable(colrio_codec_fuzz ${CMAKE_CURRENT_LIST_DIR}/codec_fuzz.cpp ${codec_sources})
target_include_directories(colrio_codec_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/core/codec/include
                                                     ${PROJECT_SOURCE_DIR}/core/geometry/include)
target_link_libraries(colrio_codec_fuzz PRIVATE Eigen3::Eigen zstd::libzstd_shared)
target_compile_options(colrio_codec_fuzz PRIVATE ${fuzz_flags} -g -O1)
target_link_options(colrio_codec_fuzz PRIVATE ${fuzz_flags})
colrio_warnings(colrio_codec_fuzz)

# Regenerates the seed corpus (corpus/codec) from the current encoder.
add_executable(colrio_codec_corpus ${CMAKE_CURRENT_LIST_DIR}/make_codec_corpus.cpp)
target_link_libraries(colrio_codec_corpus PRIVATE colrio_codec)
colrio_warnings(colrio_codec_corpus)

# The bag module (MCAP reader, CDR and ROS 1 readers, message decoders), compiled again like the
# codec above; colrio_io (its CRC-32) and colrio_geometry stay uninstrumented. See bag_fuzz.cpp.
file(GLOB bag_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/core/bag/src/*.cpp)
add_executable(colrio_bag_fuzz ${CMAKE_CURRENT_LIST_DIR}/bag_fuzz.cpp ${bag_sources})
target_include_directories(colrio_bag_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/core/bag/include)
target_link_libraries(colrio_bag_fuzz PRIVATE colrio_io colrio_geometry SQLite::SQLite3 BZip2::BZip2
                                              PkgConfig::LZ4 zstd::libzstd_shared)
target_compile_options(colrio_bag_fuzz PRIVATE ${fuzz_flags} -g -O1)
target_link_options(colrio_bag_fuzz PRIVATE ${fuzz_flags})
colrio_warnings(colrio_bag_fuzz)
