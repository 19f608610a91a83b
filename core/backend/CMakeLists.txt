# Server back-end: pose-graph factors, chordal initialisation, LM in Ceres, GNC-TLS and PCM.
colrio_module(backend DEPS colrio_place colrio_registration colrio_lidar colrio_geometry colrio_io)
# Ceres only inside the .cpp files: private, so no public header depends on it.
target_link_libraries(colrio_backend PRIVATE Ceres::ceres)
