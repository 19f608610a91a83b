# Multi-robot simulator: worlds from primitives, smooth trajectories, LiDAR/IMU/UWB models and
# the dataset generator behind colrio_sim (deploy/tools/colrio_sim.cpp).
colrio_module(sim DEPS colrio_geometry colrio_io yaml-cpp Threads::Threads)
