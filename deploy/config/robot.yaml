# robot_node configuration. Every key is optional; flags given on the command line win.
robot_id: 0
dds:
  domain: 0
  transport: udp                    # udp | shm_udp | discovery_client
  discovery_server: 127.0.0.1:11811
  # security: /etc/colrio/security  # DDS-Security (deploy/security/make-certs.sh, docs/DEPLOY.md); needs udp or shm_udp
  # initial_peers: [10.0.0.1, 10.0.0.2]  # unicast discovery where the radio drops multicast (replaces multicast)
  keyframe_rate_kBps: 60            # flow-controller budget for keyframe clouds (this robot's share of the radio); 0 = unlimited
source: generator                   # generator (synthetic keyframes) | dataset (colrio_sim's) | bag (a recording) | ros2 | sensors
generator:
  keyframes: 100
  points: 16384                     # 16384 raw points = 262 kB per keyframe
  rate_hz: 10
  robots: 3                         # swarm size, for ranges to peers
# dataset:                          # for source dataset, bag, ros2 or sensors (flags: --dataset, --bag, --setup, --robot)
#   dir: out/data/ugv3_campus        # source dataset: the dataset directory
#   bag: /data/S3E/S3E_Square_1      # source bag: rosbag2 directory, .db3, .mcap or ROS 1 .bag
#   setup: deploy/datasets/s3e.yaml  # source bag, ros2, sensors: robot table, topics, extrinsics, IMU noise
#   robot: Alpha                     # source bag, ros2, sensors: this robot's name in the setup (its id comes from there)
#   rate_factor: 0                   # 0 = as fast as the server acknowledges, 1 = real time
#   duration: 0                      # seconds of data, 0 = all
status_period_s: 1.0
# out_dir: robot0_out               # corrections.csv and world.tum (the live world poses) are written here when set;
#                                   #   under systemd: /var/lib/colrio/robot-<i> (docs/DEPLOY.md); unset, no files at all
jump_threshold_m: 0.1               # a correction moving the live world pose by more than this counts as a jump
world_pose_imu_rate_hz: 200         # the world pose between LiDAR frames, carried by the IMU; 0: frames only
feedback: false                     # true: the server's estimates go back into the odometry (docs/ARCHITECTURE.md)
