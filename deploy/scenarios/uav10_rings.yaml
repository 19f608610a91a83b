# uav10_rings: ten multirotors over a park of rings and pillars. The drones fly loops of 75-190 m
# at 1.1-2.8 m/s (about 1.25 km in total) and change height between 2.5 and 12 m; they form a
# west, an east, a north and a south group, so not every drone ever overlaps with every other.
name: uav10_rings
seed: 1
world_seed: 5
gravity: 9.80

sensors:
  body_T_lidar: {translation: [0.0, 0.0, 0.12], rpy_deg: [0, 0, 0]}
  uwb_antenna: [0.0, 0.0, 0.15]

world:
  ground:
    extent: [-100, -100, 100, 100]
    height: 0.0
    slope: [0.004, 0.006]
    reflectance: 0.2
    bumps:
      - {center: [-40, 0], height: 1.2, radius: 25}
      - {center: [40, 10], height: -0.8, radius: 20}
    waves:
      - {amplitude: 0.2, wavelength: 50, direction_deg: 60}
  objects:
    - {type: ring, position: [-42, -14, 7], major_radius: 2, minor_radius: 0.25, yaw_deg: 0, tilt_deg: 90, reflectance: 0.85}
    - {type: ring, position: [-48, 16, 8], major_radius: 2.3, minor_radius: 0.25, yaw_deg: 30, tilt_deg: 0, reflectance: 0.85}
    - {type: ring, position: [-28, 2, 5.75], major_radius: 2.6, minor_radius: 0.25, yaw_deg: 60, tilt_deg: 0, reflectance: 0.85}
    - {type: ring, position: [40, -12, 8.5], major_radius: 2.9, minor_radius: 0.25, yaw_deg: 90, tilt_deg: 90, reflectance: 0.85}
    - {type: ring, position: [46, 18, 6.5], major_radius: 2, minor_radius: 0.25, yaw_deg: 120, tilt_deg: 0, reflectance: 0.85}
    - {type: ring, position: [26, 4, 8], major_radius: 2.3, minor_radius: 0.25, yaw_deg: 150, tilt_deg: 0, reflectance: 0.85}
    - {type: ring, position: [0, 50, 10], major_radius: 2.6, minor_radius: 0.25, yaw_deg: 180, tilt_deg: 90, reflectance: 0.85}
    - {type: ring, position: [-6, 40, 5.5], major_radius: 2.9, minor_radius: 0.25, yaw_deg: 210, tilt_deg: 0, reflectance: 0.85}
    - {type: ring, position: [4, -48, 8.5], major_radius: 2, minor_radius: 0.25, yaw_deg: 240, tilt_deg: 0, reflectance: 0.85}
    - {type: ring, position: [8, -38, 6], major_radius: 2.3, minor_radius: 0.25, yaw_deg: 270, tilt_deg: 90, reflectance: 0.85}
    - {type: ring, position: [-5, 5, 6], major_radius: 3.0, minor_radius: 0.3, yaw_deg: 90, reflectance: 0.85}
    - {type: ring, position: [12, -8, 4], major_radius: 3.0, minor_radius: 0.3, yaw_deg: 10, reflectance: 0.85}
    - {type: ring, position: [-15, -25, 5], major_radius: 3.0, minor_radius: 0.3, yaw_deg: 45, reflectance: 0.85}
    - {type: ring, position: [20, 30, 7], major_radius: 3.0, minor_radius: 0.3, yaw_deg: 120, reflectance: 0.85}
    - {type: ring, position: [-60, 45, 5], major_radius: 3.0, minor_radius: 0.3, yaw_deg: 0, reflectance: 0.85}
    - {type: ring, position: [65, -40, 6], major_radius: 3.0, minor_radius: 0.3, yaw_deg: 80, reflectance: 0.85}
  scatter:
    - {type: pole, count: 40, region: [-95, -95, 95, 95], clearance: 4.0, radius: [0.3, 1.2], height: [6, 20],
       reflectance: 0.6}
    - {type: tree, count: 25, region: [-95, -95, 95, 95], clearance: 5.0, height: [5, 9], crown_radius: [1.5, 3]}

robots:
  - id: 0
    name: uav0
    kind: aerial
    speed: 2.0
    rest_before: 2.0
    ramp: 3.0
    waypoints: [[-22, -14, 6], [-25.01, -6.61, 8.99], [-33.14, -1.45, 5.42], [-43.93, -0.07, 3.13], [-54.14, -2.88, 7.13], [-60.7, -9.04, 8.66], [-61.63, -16.69, 4.36], [-56.65, -23.53, 3.66], [-47.25, -27.51, 8.1], [-36.28, -27.42, 7.93], [-27.03, -23.28, 3.53], [-22.29, -16.36, 4.54], [-23.48, -8.72, 8.75], [-30.24, -2.67, 6.93]]
  - id: 1
    name: uav1
    kind: aerial
    speed: 1.6
    rest_before: 2.0
    ramp: 3.0
    waypoints: [[-39.36, 32.83, 4.73], [-47.37, 35.98, 5.09], [-55.57, 33.62, 9.36], [-61.67, 26.4, 8.79], [-64, 16.3, 4.55], [-61.91, 6.12, 5.33], [-55.98, -1.33, 9.53], [-47.85, -4, 8.55], [-39.76, -1.15, 4.4], [-33.95, 6.44, 5.58], [-32.01, 16.67, 9.67], [-34.49, 26.71, 8.3], [-40.69, 33.79, 4.26], [-48.92, 35.97, 5.84]]
  - id: 2
    name: uav2
    kind: aerial
    speed: 1.2
    rest_before: 2.0
    ramp: 3.0
    waypoints: [[-33.83, 12.91, 6.98], [-39.58, 8.75, 4.28], [-41.98, 2.63, 2.58], [-40.34, -3.67, 5.49], [-35.13, -8.33, 6.82], [-27.86, -10, 3.75], [-20.62, -8.2, 2.8], [-15.53, -3.45, 5.99], [-14.04, 2.88, 6.54], [-16.59, 8.95, 3.28], [-22.44, 13.01, 3.14], [-29.9, 13.89, 6.42], [-36.81, 11.33, 6.15], [-41.17, 6.07, 2.9], [-41.72, -0.37, 3.58], [-38.31, -6.12, 6.74]]
  - id: 3
    name: uav3
    kind: aerial
    speed: 2.6
    rest_before: 2.0
    ramp: 3.0
    waypoints: [[59.31, -4.81, 4.08], [51.29, 0.87, 6.85], [40.16, 3, 10.95], [28.99, 0.99, 7.99], [20.85, -4.61, 4.02], [18, -12.25, 7.18], [21.23, -19.82, 10.99], [29.63, -25.23, 7.65], [40.9, -26.99, 4], [51.92, -24.61, 7.52], [59.65, -18.75, 11], [61.95, -11.03, 7.31], [58.2, -3.57, 4.01], [49.42, 1.56, 7.86]]
  - id: 4
    name: uav4
    kind: aerial
    speed: 1.8
    rest_before: 2.0
    ramp: 3.0
    waypoints: [[32.38, 29.37, 3.31], [29.1, 20.08, 6.76], [30.49, 10.22, 7.63], [36.16, 2.51, 4.14], [44.54, -0.93, 3.44], [53.33, 0.86, 6.96], [60.1, 7.38, 7.49], [62.97, 16.83, 3.94], [61.16, 26.61, 3.58], [55.16, 34.01, 7.15], [46.64, 36.99, 7.34], [37.94, 34.73, 3.76], [31.46, 27.85, 3.75], [29, 18.25, 7.33]]
  - id: 5
    name: uav5
    kind: aerial
    speed: 1.4
    rest_before: 2.0
    ramp: 3.0
    waypoints: [[17.5, -5.84, 5.08], [23.83, -8.82, 6.57], [30.78, -8.09, 8.98], [36.35, -3.86, 7.18], [38.93, 2.64, 5], [37.76, 9.53, 7.07], [33.2, 14.83, 8.99], [26.55, 16.99, 6.68], [19.74, 15.39, 5.05], [14.74, 10.5, 7.57], [13, 3.73, 8.88], [15.02, -2.96, 6.2], [20.22, -7.64, 5.22], [27.08, -8.95, 8.02], [33.64, -6.52, 8.65], [37.98, -1.04, 5.77]]
  - id: 6
    name: uav6
    kind: aerial
    speed: 2.8
    rest_before: 2.0
    ramp: 3.0
    waypoints: [[28, 50, 8.16], [24.25, 56, 11.88], [14, 60.39, 9.84], [0, 62, 6.12], [-14, 60.39, 8.16], [-24.25, 56, 11.88], [-28, 50, 9.84], [-24.25, 44, 6.12], [-14, 39.61, 8.16], [-0, 38, 11.88], [14, 39.61, 9.84], [24.25, 44, 6.12], [28, 50, 8.16]]
  - id: 7
    name: uav7
    kind: aerial
    speed: 1.1
    rest_before: 2.0
    ramp: 3.0
    waypoints: [[-17.88, 41.41, 4.07], [-17.01, 36.03, 3.1], [-12.9, 31.82, 5.15], [-6.76, 30.02, 5.8], [-0.39, 31.16, 3.65], [4.33, 34.91, 3.34], [6, 40.15, 5.54], [4.13, 45.36, 5.5], [-0.72, 48.98, 3.31], [-7.13, 49.96, 3.69], [-13.2, 48, 5.82], [-17.16, 43.68, 5.1], [-17.82, 38.28, 3.08], [-15, 33.39, 4.12], [-9.53, 30.44, 5.98], [-3.02, 30.31, 4.65], [2.62, 33.04, 3]]
  - id: 8
    name: uav8
    kind: aerial
    speed: 2.4
    rest_before: 2.0
    ramp: 3.0
    waypoints: [[5.84, -35.03, 7.33], [-7.37, -36.31, 9.99], [-17.54, -40.72, 7.67], [-21.93, -47.08, 5.01], [-19.38, -53.69, 7.33], [-10.56, -58.77, 9.99], [2.16, -60.97, 7.67], [15.37, -59.69, 5.01], [25.54, -55.28, 7.33], [29.93, -48.92, 9.99], [27.38, -42.31, 7.67], [18.56, -37.23, 5.01], [5.84, -35.03, 7.33]]
  - id: 9
    name: uav9
    kind: aerial
    speed: 1.3
    rest_before: 2.0
    ramp: 3.0
    waypoints: [[11.12, -48.55, 3.19], [16.17, -45.36, 5.99], [18.82, -40.01, 6.66], [18.27, -34.06, 3.75], [14.7, -29.28, 3.54], [9.15, -27.06, 6.48], [3.27, -28.07, 6.23], [-1.22, -32.01, 3.33], [-3, -37.71, 4.03], [-1.53, -43.5, 6.82], [2.75, -47.67, 5.68], [8.57, -48.99, 3.07], [14.23, -47.07, 4.62], [18.05, -42.48, 6.99], [18.91, -36.57, 5.07], [16.55, -31.08, 3], [11.68, -27.63, 5.25]]
