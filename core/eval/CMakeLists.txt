# Trajectory evaluation: association, Umeyama alignment, APE/RPE/drift statistics, SVG plots.
colrio_module(eval DEPS colrio_geometry colrio_io)
