# ugv3_campus: three ground vehicles on the streets of a campus (docs/DATASET.md, "Scenario files").
# Streets run along x = -60, 0, 60 and y = -60, 0, 60; buildings fill the blocks between them and
# trees, lamp posts and kiosks are scattered off the streets. Each robot drives a figure-of-eight
# of 430-500 m at 1.5 m/s, so it revisits its own streets, and the loops share the streets x = 0
# and y = 0 with the other robots. They start 30-40 m apart near the central crossing.
name: ugv3_campus
seed: 1
world_seed: 3
gravity: 9.80

sensors:
  lidar: {model: VLP-16, rings: 16, columns: 1800, rate_hz: 10, min_elevation_deg: -15, max_elevation_deg: 15,
          min_range: 0.5, max_range: 100, range_noise: 0.03, dropout: 0.02}
  imu: {model: MTi-30, rate_hz: 200, gyro_noise_density: 5.2e-4, accel_noise_density: 5.9e-4,
        gyro_bias_random_walk: 1.0e-5, accel_bias_random_walk: 1.0e-4,
        gyro_bias_initial_sigma: 2.0e-3, accel_bias_initial_sigma: 2.0e-2}
  uwb: {model: LinkTrack, rate_hz: 20, noise: 0.10, pair_bias: 0.10, dropout: 0.03, max_range: 80,
        nlos_bias: [0.3, 2.0], nlos_noise: 0.3}
  body_T_lidar: {translation: [0.1, 0.0, 0.35], rpy_deg: [0, 0, 0]}
  uwb_antenna: [-0.1, 0.0, 0.5]

world:
  ground:
    extent: [-125, -125, 125, 125]
    height: 0.0
    slope: [0.008, -0.004]
    reflectance: 0.25
    cell: 0.5
    bumps:
      - {center: [-30, 0], height: 0.8, radius: 18}
      - {center: [60, 30], height: -0.6, radius: 15}
      - {center: [0, -45], height: 0.5, radius: 12}
      - {center: [90, 90], height: 2.0, radius: 20}
    waves:
      - {amplitude: 0.12, wavelength: 45, direction_deg: 30}
      - {amplitude: 0.06, wavelength: 23, direction_deg: 110, phase_deg: 40}
  objects:
    - {type: building, name: library, position: [-30, 30], size: [32, 26, 14], yaw_deg: 0, reflectance: 0.55}
    - {type: building, name: lab_west, position: [22, 30], size: [12, 30, 9], reflectance: 0.6}
    - {type: building, name: lab_east, position: [42, 32], size: [14, 22, 17], yaw_deg: 4, reflectance: 0.5}
    - {type: building, name: hall, position: [-36, -30], size: [20, 32, 8], reflectance: 0.45}
    - {type: building, name: hall_annex, position: [-16, -40], size: [16, 12, 5], reflectance: 0.65}
    - {type: building, name: gym, position: [30, -30], size: [30, 28, 10], yaw_deg: -3, reflectance: 0.4}
    - {type: building, name: dorm_w, position: [-95, 30], size: [24, 40, 20], reflectance: 0.5}
    - {type: building, name: dorm_e, position: [95, -30], size: [22, 36, 18], yaw_deg: 8, reflectance: 0.5}
    - {type: building, name: offices_n, position: [30, 95], size: [40, 18, 12], reflectance: 0.6}
    - {type: building, name: garage_s, position: [-30, -95], size: [40, 20, 6], reflectance: 0.35}
    - {type: wall, name: court_wall, from: [-45, 10], to: [-15, 10], height: 1.8, thickness: 0.4, reflectance: 0.7}
    - {type: wall, name: yard_wall, from: [12, -10], to: [12, -48], height: 2.5, thickness: 0.3, reflectance: 0.6}
    - {type: wall, name: fence_n, from: [-100, 75], to: [-20, 75], height: 1.2, thickness: 0.2, reflectance: 0.8}
  scatter:
    - {type: tree, count: 110, region: [-120, -120, 120, 120], clearance: 3.0, trunk_radius: [0.15, 0.35],
       height: [5, 10], crown_radius: [1.5, 3.0]}
    - {type: pole, count: 60, region: [-75, -75, 75, 75], clearance: 3.0, radius: [0.06, 0.12], height: [4, 7],
       reflectance: 0.8}
    - {type: box, count: 20, region: [-110, -110, 110, 110], clearance: 3.5, size_x: [1, 3], size_y: [1, 2.5],
       height: [1, 2.5], reflectance: 0.7}

robots:
  - id: 0
    name: ugv0
    kind: ground
    speed: 1.5
    ride_height: 0.45
    waypoints: [[-20, 0], [-31.33, 0], [-42.67, 0], [-54, 0], [-60, 6], [-60, 15.6], [-60, 25.2], [-60, 34.8], [-60, 44.4], [-60, 54], [-54, 60], [-44.4, 60], [-34.8, 60], [-25.2, 60], [-15.6, 60], [-6, 60], [0, 54], [0, 44.4], [0, 34.8], [0, 25.2], [0, 15.6], [0, 6], [0, -6], [0, -15.6], [0, -25.2], [0, -34.8], [0, -44.4], [0, -54], [-6, -60], [-15.6, -60], [-25.2, -60], [-34.8, -60], [-44.4, -60], [-54, -60], [-60, -54], [-60, -44.4], [-60, -34.8], [-60, -25.2], [-60, -15.6], [-60, -6], [-54, 0], [-42, 0], [-30, 0]]
  - id: 1
    name: ugv1
    kind: ground
    speed: 1.4
    ride_height: 0.45
    waypoints: [[20, 0], [31.33, 0], [42.67, 0], [54, 0], [60, -6], [60, -15.6], [60, -25.2], [60, -34.8], [60, -44.4], [60, -54], [54, -60], [44.4, -60], [34.8, -60], [25.2, -60], [15.6, -60], [6, -60], [0, -54], [0, -44.4], [0, -34.8], [0, -25.2], [0, -15.6], [0, -6], [0, 6], [0, 15.6], [0, 25.2], [0, 34.8], [0, 44.4], [0, 54], [6, 60], [15.6, 60], [25.2, 60], [34.8, 60], [44.4, 60], [54, 60], [60, 54], [60, 44.4], [60, 34.8], [60, 25.2], [60, 15.6], [60, 6], [54, 0], [42, 0], [30, 0]]
  - id: 2
    name: ugv2
    kind: ground
    speed: 1.6
    ride_height: 0.45
    waypoints: [[0, -25], [0, -34.67], [0, -44.33], [0, -54], [-6, -60], [-15.6, -60], [-25.2, -60], [-34.8, -60], [-44.4, -60], [-54, -60], [-60, -54], [-60, -44.18], [-60, -34.36], [-60, -24.55], [-60, -14.73], [-60, -4.91], [-60, 4.91], [-60, 14.73], [-60, 24.55], [-60, 34.36], [-60, 44.18], [-60, 54], [-54, 60], [-44.18, 60], [-34.36, 60], [-24.55, 60], [-14.73, 60], [-4.91, 60], [4.91, 60], [14.73, 60], [24.55, 60], [34.36, 60], [44.18, 60], [54, 60], [60, 54], [60, 44.18], [60, 34.36], [60, 24.55], [60, 14.73], [60, 4.91], [60, -4.91], [60, -14.73], [60, -24.55], [60, -34.36], [60, -44.18], [60, -54], [54, -60], [42.67, -60], [31.33, -60], [20, -60]]
