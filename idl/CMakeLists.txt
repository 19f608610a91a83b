# colrio_msgs: the topic types, generated from idl/*.idl by fastddsgen at build time into the build
# tree (nothing generated is committed).
find_program(FASTDDSGEN fastddsgen REQUIRED)

set(idl_names Common Keyframe RangeBatch Correction NodeStatus WorldPose Receipt)
set(gen_dir ${CMAKE_CURRENT_BINARY_DIR}/gen)
set(gen_sources)
set(idl_files)
foreach(name ${idl_names})
  list(APPEND idl_files ${CMAKE_CURRENT_SOURCE_DIR}/${name}.idl)
endforeach()
# fastddsgen preprocesses every file it reads, the included Common.idl too, into
# <temp dir>/<file>.cc. With the default /tmp, parallel jobs overwrote each other's Common.idl.cc
# and one parsed it half written ("Common.idl:1:0: mismatched input '<EOF>'"): each job has its own.
foreach(name ${idl_names})
  set(outputs ${gen_dir}/colrio/msgs/${name}.cxx ${gen_dir}/colrio/msgs/${name}.h
              ${gen_dir}/colrio/msgs/${name}PubSubTypes.cxx ${gen_dir}/colrio/msgs/${name}PubSubTypes.h)
  add_custom_command(
    OUTPUT ${outputs}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${gen_dir}/colrio/msgs ${gen_dir}/tmp/${name}
    COMMAND ${FASTDDSGEN} -replace -cs -t ${gen_dir}/tmp/${name} -d ${gen_dir}/colrio/msgs
            -I ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/${name}.idl > ${gen_dir}/${name}.fastddsgen.log
    DEPENDS ${idl_files}
    COMMENT "fastddsgen ${name}.idl"
    VERBATIM)
  list(APPEND gen_sources ${gen_dir}/colrio/msgs/${name}.cxx ${gen_dir}/colrio/msgs/${name}PubSubTypes.cxx)
endforeach()

add_library(colrio_msgs STATIC ${gen_sources})
# Generated headers include each other by bare name ("Common.h"), so both levels are on the path;
# our code includes them as <colrio/msgs/Keyframe.h>.
target_include_directories(colrio_msgs PUBLIC ${gen_dir} ${gen_dir}/colrio/msgs)
target_link_libraries(colrio_msgs PUBLIC fastrtps fastcdr)
target_include_directories(colrio_msgs PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(colrio_msgs PUBLIC Eigen3::Eigen)
