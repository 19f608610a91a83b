# ugv1_campus_patrol: one vehicle of ugv3_campus (its world and sensors: `base`) driving its
# figure-of-eight four times, 1840 m in about 20 minutes: a long mission on a route driven again
# and again, where a robot's memory must stay bounded (docs/BENCHMARKS.md, memory) and its
# odometry must not drift off its own earlier laps. Scattered objects keep clear of this robot's
# path only, so a few stand where the other two drove in ugv3_campus.
base: ugv3_campus.yaml
name: ugv1_campus_patrol
robots:
  - id: 0
    name: ugv0
    kind: ground
    speed: 1.5
    ride_height: 0.45
    laps: 4
    waypoints: [[-20, 0], [-31.33, 0], [-42.67, 0], [-54, 0], [-60, 6], [-60, 15.6], [-60, 25.2], [-60, 34.8], [-60, 44.4], [-60, 54], [-54, 60], [-44.4, 60], [-34.8, 60], [-25.2, 60], [-15.6, 60], [-6, 60], [0, 54], [0, 44.4], [0, 34.8], [0, 25.2], [0, 15.6], [0, 6], [0, -6], [0, -15.6], [0, -25.2], [0, -34.8], [0, -44.4], [0, -54], [-6, -60], [-15.6, -60], [-25.2, -60], [-34.8, -60], [-44.4, -60], [-54, -60], [-60, -54], [-60, -44.4], [-60, -34.8], [-60, -25.2], [-60, -15.6], [-60, -6], [-54, 0], [-42, 0], [-30, 0]]
