# File formats: datasets, trajectories (TUM, KITTI), point clouds (PCD), pose graphs (g2o, pyfg).
colrio_module(io DEPS colrio_geometry yaml-cpp)
