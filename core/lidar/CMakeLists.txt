# LiDAR scan preprocessing: range crop and voxel-grid downsampling.
colrio_module(lidar DEPS colrio_geometry)
