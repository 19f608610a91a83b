# Place recognition on the server: Scan Context++ polar contexts (ring key, sector key, column
# shift giving yaw, lateral augmentation), their 8-bit message form, and a kd-tree database over
# ring keys with candidate retrieval across robots.
colrio_module(place DEPS colrio_geometry colrio_codec nanoflann::nanoflann)
