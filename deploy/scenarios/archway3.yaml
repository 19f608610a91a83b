# archway3: three ground robots on long forward paths (380-450 m, no loops) through a landscape
# of archways, each path crossing the other two only once: few loop closures, so UWB ranges carry
# the inter-robot constraints. They start far apart (more than the 80 m UWB range).
name: archway3
seed: 1
world_seed: 9
gravity: 9.80

world:
  ground:
    extent: [-200, -200, 200, 200]
    height: 0.0
    slope: [0.006, 0.01]
    reflectance: 0.3
    bumps:
      - {center: [0, 0], height: 1.5, radius: 30}
      - {center: [-90, 60], height: 2.5, radius: 25}
      - {center: [100, -70], height: -1.5, radius: 28}
    waves:
      - {amplitude: 0.15, wavelength: 40, direction_deg: 15}
  objects:
    - {type: archway, position: [-151.1, -1.06], yaw_deg: 23.01, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.7000000000000001}
    - {type: archway, position: [-91.09, 4.52], yaw_deg: -11.05, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.4}
    - {type: archway, position: [-28.09, -11.96], yaw_deg: -9.44, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.5}
    - {type: archway, position: [31.59, -3.9], yaw_deg: 24.83, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.6000000000000001}
    - {type: archway, position: [87.95, 28.72], yaw_deg: 26.45, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.7000000000000001}
    - {type: archway, position: [147.29, 39.27], yaw_deg: -7.62, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.4}
    - {type: archway, position: [-31.65, -147.6], yaw_deg: 90.82, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.7000000000000001}
    - {type: archway, position: [-26.66, -86.73], yaw_deg: 78.57, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.4}
    - {type: archway, position: [-7.8, -28.49], yaw_deg: 67.02, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.5}
    - {type: archway, position: [17.8, 28.49], yaw_deg: 67.02, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.6000000000000001}
    - {type: archway, position: [36.66, 86.73], yaw_deg: 78.57, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.7000000000000001}
    - {type: archway, position: [41.65, 147.6], yaw_deg: 90.82, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.4}
    - {type: archway, position: [-153.59, -116], yaw_deg: 57.88, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.7000000000000001}
    - {type: archway, position: [-108.62, -75.05], yaw_deg: 30.58, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.4}
    - {type: archway, position: [-56.46, -40.51], yaw_deg: 44.89, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.5}
    - {type: archway, position: [-25, 12.5], yaw_deg: 66.99, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.6000000000000001}
    - {type: archway, position: [6.46, 65.51], yaw_deg: 44.89, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.7000000000000001}
    - {type: archway, position: [58.62, 100.05], yaw_deg: 30.58, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.4}
    - {type: archway, position: [103.59, 141], yaw_deg: 57.88, width: 7, height: 4.5, pillar: 1.0, depth: 1.5, reflectance: 0.5}
  scatter:
    - {type: tree, count: 140, region: [-195, -195, 195, 195], clearance: 4.0}
    - {type: box, count: 40, region: [-190, -190, 190, 190], clearance: 5.0, size_x: [2, 8], size_y: [2, 6],
       height: [1.5, 6], reflectance: 0.55}
    - {type: pole, count: 40, region: [-190, -190, 190, 190], clearance: 3.0}

robots:
  - id: 0
    name: rover0
    kind: ground
    speed: 1.5
    ride_height: 0.45
    waypoints: [[-185, -20], [-173.79, -13.05], [-162.51, -6.58], [-151.1, -1.06], [-139.52, 3.18], [-127.73, 5.88], [-115.72, 6.95], [-103.5, 6.43], [-91.09, 4.52], [-78.53, 1.55], [-65.89, -2.07], [-53.22, -5.85], [-40.6, -9.3], [-28.09, -11.96], [-15.74, -13.43], [-3.59, -13.44], [8.35, -11.83], [20.07, -8.6], [31.59, -3.9], [42.94, 1.99], [54.19, 8.67], [65.4, 15.68], [76.63, 22.52], [87.95, 28.72], [99.41, 33.85], [111.05, 37.59], [122.92, 39.75], [135, 40.28], [147.29, 39.27], [159.75, 36.96], [172.34, 33.73], [185, 30]]
  - id: 1
    name: rover1
    kind: ground
    speed: 1.3
    ride_height: 0.45
    waypoints: [[-30, -185], [-30.71, -172.5], [-31.3, -160.03], [-31.65, -147.6], [-31.65, -135.24], [-31.22, -122.96], [-30.27, -110.77], [-28.76, -98.7], [-26.66, -86.73], [-23.95, -74.88], [-20.65, -63.14], [-16.82, -51.5], [-12.5, -39.96], [-7.8, -28.49], [-2.8, -17.07], [2.38, -5.69], [7.62, 5.69], [12.8, 17.07], [17.8, 28.49], [22.5, 39.96], [26.82, 51.5], [30.65, 63.14], [33.95, 74.88], [36.66, 86.73], [38.76, 98.7], [40.27, 110.77], [41.22, 122.96], [41.65, 135.24], [41.65, 147.6], [41.3, 160.03], [40.71, 172.5], [40, 185]]
  - id: 2
    name: rover2
    kind: ground
    speed: 1.7
    ride_height: 0.45
    waypoints: [[-170, -150], [-165.01, -138.24], [-159.64, -126.81], [-153.59, -116], [-146.6, -106.02], [-138.54, -96.99], [-129.42, -88.91], [-119.37, -81.67], [-108.62, -75.05], [-97.5, -68.75], [-86.38, -62.45], [-75.63, -55.83], [-65.58, -48.59], [-56.46, -40.51], [-48.4, -31.48], [-41.41, -21.5], [-35.36, -10.69], [-29.99, 0.74], [-25, 12.5], [-20.01, 24.26], [-14.64, 35.69], [-8.59, 46.5], [-1.6, 56.48], [6.46, 65.51], [15.58, 73.59], [25.63, 80.83], [36.38, 87.45], [47.5, 93.75], [58.62, 100.05], [69.37, 106.67], [79.42, 113.91], [88.54, 121.99], [96.6, 131.02], [103.59, 141], [109.64, 151.81], [115.01, 163.24], [120, 175]]
