format: coopslam-henhouse-truth
version: 1
frame: 'ground truth: the robot''s start pose is (0, 0, 0); metres, radians'
start_in_house: [0.925, 0.475, 0.0]
seed: 0
files:
  log: henhouse.clf.gz
  groundtruth: groundtruth.tum
lengths:
  house_length: 10.0
  aisle_width: 0.82
  row_length: 6.3
  house_width: 5.32
  row_depth: 1.3
  side_aisle_width: 0.95
  near_cross_aisle: 1.85
  far_cross_aisle: 1.85
quantities:
- name: house_length
  true_length: 10.0
  unknown: 0.0
  lines:
  - label: aisle 1 y-0.15
    from: [3.575, -0.15]
    to: [4.575, -0.15]
  - label: aisle 1 y+0.00
    from: [3.575, 0.0]
    to: [4.575, 0.0]
  - label: aisle 1 y+0.15
    from: [3.575, 0.15]
    to: [4.575, 0.15]
  - label: aisle 2 y-0.15
    from: [3.575, 2.035]
    to: [4.575, 2.035]
  - label: aisle 2 y+0.00
    from: [3.575, 2.185]
    to: [4.575, 2.185]
  - label: aisle 2 y+0.15
    from: [3.575, 2.335]
    to: [4.575, 2.335]
  - label: aisle 3 y-0.15
    from: [3.575, 4.22]
    to: [4.575, 4.22]
  - label: aisle 3 y+0.00
    from: [3.575, 4.37]
    to: [4.575, 4.37]
  - label: aisle 3 y+0.15
    from: [3.575, 4.52]
    to: [4.575, 4.52]
- name: aisle_width
  true_length: 0.82
  unknown: 1.0
  lines:
  - label: aisle 2 x2.85
    from: [1.925, 2.135]
    to: [1.925, 2.235]
  - label: aisle 2 x3.33
    from: [2.402778, 2.135]
    to: [2.402778, 2.235]
  - label: aisle 2 x3.81
    from: [2.880556, 2.135]
    to: [2.880556, 2.235]
  - label: aisle 2 x4.28
    from: [3.358333, 2.135]
    to: [3.358333, 2.235]
  - label: aisle 2 x4.76
    from: [3.836111, 2.135]
    to: [3.836111, 2.235]
  - label: aisle 2 x5.24
    from: [4.313889, 2.135]
    to: [4.313889, 2.235]
  - label: aisle 2 x5.72
    from: [4.791667, 2.135]
    to: [4.791667, 2.235]
  - label: aisle 2 x6.19
    from: [5.269444, 2.135]
    to: [5.269444, 2.235]
  - label: aisle 2 x6.67
    from: [5.747222, 2.135]
    to: [5.747222, 2.235]
  - label: aisle 2 x7.15
    from: [6.225, 2.135]
    to: [6.225, 2.235]
- name: row_length
  true_length: 6.3
  unknown: 0.0
  lines:
  - label: row 1 y0.15
    from: [0.425, 0.625]
    to: [7.725, 0.625]
  - label: row 1 y0.30
    from: [0.425, 0.775]
    to: [7.725, 0.775]
  - label: row 1 y1.00
    from: [0.425, 1.475]
    to: [7.725, 1.475]
  - label: row 1 y1.15
    from: [0.425, 1.625]
    to: [7.725, 1.625]
  - label: row 2 y0.15
    from: [0.425, 2.745]
    to: [7.725, 2.745]
  - label: row 2 y0.30
    from: [0.425, 2.895]
    to: [7.725, 2.895]
  - label: row 2 y1.00
    from: [0.425, 3.595]
    to: [7.725, 3.595]
  - label: row 2 y1.15
    from: [0.425, 3.745]
    to: [7.725, 3.745]
outline:
  segments:
  - [-0.925, -0.475, -0.925, 4.845, end_wall]
  - [9.075, -0.475, 9.075, 4.845, end_wall]
  - [-0.925, -0.475, 6.875, -0.475, side_wall]
  - [6.875, -0.475, 8.075, -0.475, fan_guard]
  - [8.075, -0.475, 9.075, -0.475, side_wall]
  - [-0.925, 4.845, 6.875, 4.845, side_wall]
  - [6.875, 4.845, 8.075, 4.845, fan_guard]
  - [8.075, 4.845, 9.075, 4.845, side_wall]
  - [0.925, 0.475, 7.225, 0.475, cage_face]
  - [0.925, 1.775, 7.225, 1.775, cage_face]
  - [0.925, 0.475, 0.925, 1.775, row_end]
  - [7.225, 0.475, 7.225, 1.775, row_end]
  - [0.925, 2.595, 7.225, 2.595, cage_face]
  - [0.925, 3.895, 7.225, 3.895, cage_face]
  - [0.925, 2.595, 0.925, 3.895, row_end]
  - [7.225, 2.595, 7.225, 3.895, row_end]
  circles:
  - [0.775, 1.125, 0.15, pillar]
  - [7.375, 1.125, 0.15, pillar]
  - [0.775, 3.245, 0.15, pillar]
  - [7.375, 3.245, 0.15, pillar]
params:
  layout:
    house_length: 10.0
    row_length: 6.3
    rows: 2
    row_depth: 1.3
    aisle_width: 0.82
    side_aisle_width: 0.95
    near_cross_aisle: null
    mesh_pass: 0.3
    divider_spacing: 1.05
    divider_pass: 0.3
    post_spacing: 2.4
    post_radius: 0.025
    pillars: true
    pillar_radius: 0.15
    feed_trough_depth: 0.0
    fan_openings: 1
    fan_width: 1.2
    fan_pass: 0.8
    people: 1
    birds: 2
  sensor:
    rate_hz: 2.0
    angular_resolution_deg: 1.0
    range_min: 0.1
    range_max: 40.0
    range_noise: 0.02
    dropout: 0.01
    offset: [0.15, 0.0, 0.0]
  odometry:
    scale_error: 0.005
    heading_drift_deg_per_m: 0.02
    trans_noise: 0.005
    heading_noise_deg: 0.05
    turn_noise: 0.01
  path:
    speed: 0.5
    turn_radius: 0.8
    overlap: 3.0
    robot_length: 0.49
    robot_width: 0.5
    min_clearance: 0.1
  start_stamp: 0.0
