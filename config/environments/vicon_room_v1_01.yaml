# Environment "vicon_room_v1_01": obstacles around the EuRoC Vicon room (flight area about x -2.3..2.1,
# y -2.5..3.3, z 0.9..1.9 m in V1_01) for the LOS / NLOS state of each BS link (los_mode: geometry).
# The five BSs of config/base_stations.yaml stand outside the 8 x 8 x 3 m room (6 to 43 m from its centre). The
# room's walls are taken as open (the flight area is fenced by nets, and the BSs are in the surrounding hall);
# what blocks links are the obstacles below, each placed between the flight area and one BS so that the link is
# blocked for part of the flight. BS5 (at [-4, -14, 6]) has no obstacle and stays LOS.
# Read by src/radio/environment.cpp (common/yaml_fields.h: unknown keys are errors). Keys of an obstacle:
#   name                 label used in messages and figures
#   box_min_m, box_max_m an axis-aligned box [x, y, z] (world frame) [m]   -- or --
#   polygon_m, z_range_m a vertical prism: x-y vertices [[x, y], ...] (>= 3, simple) and [z_min, z_max] [m]
#   penetration_loss_db  loss of the direct path through it [dB], >= 0 [30]; above 60 dB the direct path is dropped
name: vicon_room_v1_01
obstacles:
  - {name: equipment_rack_west, box_min_m: [-4.6, -3.6, 0.0], box_max_m: [-4.0, -2.6, 2.6], penetration_loss_db: 40}
  - {name: partition_north_east, polygon_m: [[3.0, 5.0], [4.2, 5.0], [4.2, 5.2], [3.0, 5.2]], z_range_m: [0.0, 2.8], penetration_loss_db: 15}
  - {name: column_north_west, box_min_m: [-3.4, 3.8, 0.0], box_max_m: [-2.6, 4.6, 8.0], penetration_loss_db: 70}
  - {name: machine_south_east, polygon_m: [[3.2, -4.0], [5.0, -4.6], [5.6, -3.2], [3.8, -2.6]], z_range_m: [0.0, 2.4], penetration_loss_db: 35}
