# Scan registration: kd-tree, GICP covariances and factor, parallel reduction, SE(3) optimiser.
colrio_module(registration DEPS colrio_lidar colrio_geometry Threads::Threads)
