# Server back-end: pose-graph factors, chordal initialisation, LM in Ceres, GNC-TLS and PCM.
colrio_module(backend DEPS colrio_place colrio_registration colrio_lidar colrio_geometry colrio_io colrio_codec)
# Ceres only inside the .cpp files: private, so no public header depends on it.
target_link_libraries(colrio_backend PRIVATE Ceres::ceres)
# CHOLMOD (SuiteSparse, which Ceres uses too) for the supernodal Cholesky of the chordal systems,
# whose random loop closures make the factor nearly dense: private, behind Eigen's wrapper.
find_path(COLRIO_CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(COLRIO_CHOLMOD_LIBRARY cholmod REQUIRED)
target_include_directories(colrio_backend PRIVATE ${COLRIO_CHOLMOD_INCLUDE_DIR})
target_link_libraries(colrio_backend PRIVATE ${COLRIO_CHOLMOD_LIBRARY})
# OpenMP only to hold CHOLMOD's parallel regions at one thread (levenberg_marquardt.cpp).
find_package(OpenMP REQUIRED)
target_link_libraries(colrio_backend PRIVATE OpenMP::OpenMP_CXX)
