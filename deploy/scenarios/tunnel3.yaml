# tunnel3: three ground robots in a long L-shaped tunnel built from identical 12 m segments (a rib
# and a ceiling lamp each): perceptual aliasing along the axis and little geometry to constrain
# motion along it. The legs meet at a closed corner, so radios in different legs have no line of
# sight. Robot 0 drives up and down the east leg, robot 1 goes from the east leg round the corner
# into the north leg, robot 2 from the north leg into the east leg; 250-320 m each.
name: tunnel3
seed: 1
world_seed: 1
gravity: 9.80

sensors:
  body_T_lidar: {translation: [0.0, 0.0, 0.4], rpy_deg: [0, 0, 0]}
  uwb_antenna: [0.0, 0.1, 0.6]

world:
  ground:
    extent: [-20, -20, 230, 190]
    height: 0.0
    reflectance: 0.3
    waves:
      - {amplitude: 0.03, wavelength: 30, direction_deg: 0}
  objects:
    # East leg along +x from x = 0 to x = 192, 6 m wide, 5 m high (16 segments of 12 m).
    - {type: tunnel, name: east, start: [0, 0], yaw_deg: 0, segments: 16, segment_length: 12, width: 6, height: 5,
       wall_thickness: 0.6, rib_width: 0.4, rib_depth: 0.35, reflectance: 0.45}
    # North leg along +y from y = 3 to y = 171 at x = 195 (14 segments).
    - {type: tunnel, name: north, start: [195, 3], yaw_deg: 90, segments: 14, segment_length: 12, width: 6, height: 5,
       wall_thickness: 0.6, rib_width: 0.4, rib_depth: 0.35, reflectance: 0.45}
    # The corner chamber x in [192, 198], y in [-3, 3]: closed to the south and east, with a roof.
    - {type: box, name: corner_south, position: [195.3, -3.3], size: [6.6, 0.6, 5.0], reflectance: 0.45}
    - {type: box, name: corner_east, position: [198.3, 0], size: [0.6, 7.2, 5.0], reflectance: 0.45}
    - {type: box, name: corner_roof, position: [195, 0], size: [7.2, 7.2, 0.6], elevation: 5.0, reflectance: 0.45}
    # Outside: a few hills of rubble near the portals.
    - {type: box, name: portal_spoil, position: [-10, 10], size: [6, 4, 2], reflectance: 0.3}
    - {type: tree, name: portal_tree, position: [-8, -8], height: 7, crown_radius: 2.5}

robots:
  - id: 0
    name: crawler0
    kind: ground
    speed: 1.2
    waypoints: [[100, 0], [85, 0.4], [70, -0.3], [55, 0.5], [40, 0], [25, -0.4], [12, 0], [25, 0.5], [40, -0.4],
                [60, 0.3], [80, -0.5], [100, 0.4], [120, 0], [140, -0.4], [160, 0.5], [176, 0], [160, -0.5],
                [140, 0.3], [120, 0]]
  - id: 1
    name: crawler1
    kind: ground
    speed: 1.3
    waypoints: [[150, 0], [165, 0.5], [178, -0.3], [184, 0], [190, 0], [193.5, 1], [195, 4], [195, 10], [195, 20],
                [195.5, 40], [194.5, 60], [195.4, 80], [194.6, 100], [195.3, 120], [195, 150], [194.6, 130],
                [195.4, 110], [194.6, 90], [195, 70]]
  - id: 2
    name: crawler2
    kind: ground
    speed: 1.3
    waypoints: [[195, 40], [195.4, 28], [195, 16], [195, 10], [195, 4], [193.5, 1], [190, 0], [184, 0], [170, 0.5],
                [150, -0.4], [130, 0.5], [110, -0.3], [90, 0.4], [70, 0], [50, -0.5], [30, 0.3], [20, 0],
                [35, -0.3], [50, 0.3], [60, 0]]
