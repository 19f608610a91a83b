# Robot front-end: deskew, the fixed-lag smoother (Ceres, used only inside src/*.cpp) and, later,
# the LiDAR-inertial odometry built on registration and lidar.
colrio_module(odometry DEPS colrio_registration colrio_lidar colrio_imu colrio_io colrio_geometry Ceres::ceres)
