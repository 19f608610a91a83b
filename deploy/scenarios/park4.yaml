# park4: four ground robots, each driving two laps of its own loop in its own corner of a park
# full of trees. No robot drives where another does, so no inter-robot loop can join them: UWB
# ranges alone (trunks block some) put them in one frame. Written after the realism code (#25) as
# a world the back end was not tuned on; run it plain and with --realism hard.
name: park4
seed: 1
world_seed: 21
gravity: 9.80

world:
  ground:
    extent: [-80, -80, 80, 80]
    slope: [0.004, -0.006]
    reflectance: 0.3
    bumps:
      - {center: [0, 0], height: 1.0, radius: 18}
      - {center: [-50, 20], height: -0.6, radius: 12}
    waves:
      - {amplitude: 0.08, wavelength: 25, direction_deg: 40}
  scatter:
    - {type: tree, count: 220, region: [-76, -76, 76, 76], clearance: 2.5}
    - {type: box, count: 30, region: [-76, -76, 76, 76], clearance: 2.5, size_x: [1.5, 2.0], size_y: [0.5, 0.7],
       height: [0.5, 0.9], reflectance: 0.5}
    - {type: pole, count: 20, region: [-76, -76, 76, 76], clearance: 2.0}

robots:
  - id: 0
    name: walker0
    kind: ground
    speed: 1.3
    ride_height: 0.45
    laps: 2
    waypoints: [[-13.00, -35.00], [-18.12, -18.12], [-35.00, -15.64], [-51.88, -18.12], [-57.00, -35.00], [-49.24, -49.24], [-35.00, -59.64], [-20.76, -49.24], [-13.00, -35.00]]
  - id: 1
    name: walker1
    kind: ground
    speed: 1.5
    ride_height: 0.45
    laps: 2
    waypoints: [[35.00, -15.64], [51.88, -18.12], [57.00, -35.00], [49.24, -49.24], [35.00, -59.64], [20.76, -49.24], [13.00, -35.00], [18.12, -18.12], [35.00, -15.64]]
  - id: 2
    name: walker2
    kind: ground
    speed: 1.2
    ride_height: 0.45
    laps: 2
    waypoints: [[16.48, 28.26], [25.41, 14.44], [42.98, 13.09], [52.63, 26.78], [57.82, 43.31], [44.01, 54.32], [27.93, 54.43], [12.75, 45.38], [16.48, 28.26]]
  - id: 3
    name: walker3
    kind: ground
    speed: 1.4
    ride_height: 0.45
    laps: 2
    waypoints: [[-24.00, 15.95], [-41.18, 11.95], [-51.77, 25.32], [-58.05, 41.18], [-46.00, 54.05], [-29.79, 54.45], [-13.66, 47.32], [-15.55, 29.79], [-24.00, 15.95]]
