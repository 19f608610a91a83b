colrio_module(geometry)
