# Environment "factory_hall": a 40 x 30 x 8 m production hall (x -20..20, y -15..15) around the V1_01 flight area,
# dense high clutter (InF-DH: machines taller than the receiver, BSs above the clutter), for los_mode: geometry.
# Machines, a shelf row and two columns block the BSs of config/base_stations.yaml for parts of the flight.
# The hall's outer walls are not obstacles (BS3 at [25, -35, 4] is taken to sit in an adjoining bay with an open
# gate). Keys: see config/environments/vicon_room_v1_01.yaml.
name: factory_hall
obstacles:
  - {name: press_line_west, box_min_m: [-6.5, -5.4, 0.0], box_max_m: [-5.5, -4.8, 3.5], penetration_loss_db: 45}
  - {name: shelf_row_north, box_min_m: [3.2, 5.0, 0.0], box_max_m: [5.5, 6.0, 4.0], penetration_loss_db: 25}
  - {name: column_a, box_min_m: [-3.5, 4.0, 0.0], box_max_m: [-3.0, 4.5, 8.0], penetration_loss_db: 70}
  - {name: column_b, box_min_m: [2.5, -4.5, 0.0], box_max_m: [3.0, -4.0, 8.0], penetration_loss_db: 70}
  - {name: robot_cell_south, polygon_m: [[-3.0, -6.5], [0.5, -7.0], [1.0, -5.0], [-2.5, -4.5]], z_range_m: [0.0, 2.8], penetration_loss_db: 35}
  - {name: conveyor_east, polygon_m: [[4.0, -1.0], [9.0, -1.0], [9.0, 0.0], [4.0, 0.0]], z_range_m: [0.0, 1.6], penetration_loss_db: 20}
