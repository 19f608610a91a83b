# IMU preintegration on the manifold (Forster et al.), the IMU state and gravity alignment.
# io provides the sample type (io::ImuSample) and the sensor description (io::ImuInfo).
colrio_module(imu DEPS colrio_geometry colrio_io)
