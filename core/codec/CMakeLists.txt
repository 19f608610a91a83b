# Keyframe codec: point-cloud blobs (quantised, lossless, raw float32) and 8-bit place descriptors.
colrio_module(codec DEPS colrio_geometry zstd::libzstd_shared)
