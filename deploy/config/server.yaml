# central_server configuration. Every key is optional; flags given on the command line win.
dds:
  domain: 0                         # DDS domain id, 0..232
  transport: udp                    # udp | shm_udp | discovery_client
  discovery_server: 127.0.0.1:11811 # for discovery_client: `fastdds discovery -i 0 -l 127.0.0.1 -p 11811`
  # security: /etc/colrio/security  # DDS-Security (deploy/security/make-certs.sh, docs/DEPLOY.md); needs udp or shm_udp
  # initial_peers: [10.0.0.1, 10.0.0.2]  # unicast discovery where the radio drops multicast (replaces multicast)
  # profiles: /path/to/colrio_profiles.xml   (default: the qos/ file of this build)
out_dir: server_out                 # robot_<id>.tum, graph.g2o, summary.json, backend_journal.bin, ...
status_period_s: 1.0                # NodeStatus and status.csv cadence
clock_warn_ms: 20                   # warn when a robot's clock is this far off the server's (chrony: docs/DEPLOY.md)
queue_capacity: 64                  # pose parts, clouds and range batches (each) between the DDS listener and the worker
backend:
  loops: true                       # place recognition and loop closures
  ranges: true                      # UWB range factors
  calibrate_noise: false            # re-estimate the odometry's and the loops' noise from the
                                    # residuals (docs/CONFIG.md: off, since shared errors fool it)
  update_keyframes_per_robot: 1     # back-end update (loops, ranges, robust solve) after every
                                    # K keyframes taken, K = robots so far x this: by the input, not
                                    # the clock, so a --replay updates where the live run did. 1:
                                    # about once per keyframe period of each robot (a keyframe per
                                    # metre), the cadence the mapper's solve budget is set for
  map_voxel_m: 0.2                  # resolution of the merged map written on shutdown
  map_format: pcd                   # its file: pcd (binary), pcd-compressed or ply (through pcl::io)
  cloud_wait_s: 1.0                 # a due update waits this long for the clouds its keyframes announced
  restart_root_wait_s: 10           # restarted without a journal to resume (world_root.json in out_dir):
                                    # wait this long for the last run's world robot, so the world
                                    # frame stays the same (with one, the journal brings it back)
  # dataset: /path/to/dataset       # its dataset.yaml gives the antenna lever arms
  # setup: deploy/datasets/s3e.yaml # or, for a recorded bag, its setup file does (not both)
  # uwb_max_rssi_gap_db: 10         # ranges whose radio reports rx_rssi - fp_rssi above this (dB)
  #                                 # are dropped as likely NLOS (DW1000 guidance)
view:                               # what rviz2 / Foxglove get: rt/colrio/map, graph, robot_<id>/path
  map_voxel_m: 0.5                  # the viewers' map, lighter than map.pcd (published to a matched
                                    # reader, recorded with `record`)
  period_s: 10                      # source seconds between two maps, paths and graphs (the map
                                    # decodes every cloud; paths grow with the mission); poses go
                                    # after every update
# record: server_out/mission.mcap   # the view after every update as MCAP (Foxglove opens it); --record
limits:
  max_robots: 64                    # robot ids 0..max_robots-1 are accepted
  max_cloud_points: 1048576
  max_cloud_bytes: 33554432
  max_descriptor_bytes: 65536
  max_ranges_per_batch: 100000
