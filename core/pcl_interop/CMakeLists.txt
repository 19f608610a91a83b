# PCL interop for users who embed the library: conversions to and from pcl::PointCloud<PointXYZI>
# and map files written through pcl::io. Not part of colrio_core (see core/CMakeLists.txt).
colrio_module(pcl_interop DEPS colrio_geometry pcl_common)
# libpcl_io itself, not the pcl_io target: that target's interface lists VTK's rendering, Qt and
# OpenNI (and does not even generate here: VTK::mpi wants MPI::MPI_C, and C is not enabled), while
# the library needs only the few VTK io libraries it loads itself.
target_link_libraries(colrio_pcl_interop PRIVATE ${PCL_IO_LIBRARY})
