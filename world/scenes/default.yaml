format: memorial-iqa/scene
version: 1
name: default
seed: 0
room: {size_x: 5.45, size_y: 4.4, wall_height: 2.4, wall_thickness: 0.1}
dock: {x: 1.1012, y: 2.9531, yaw: 0.1593}
furniture:
- name: counter_0
  center: [5.15, 2.49, 0.45]
  size: [0.6, 0.94, 0.9]
  yaw: 3.141592653589793
  kind: counter
  color: [0.9181, 0.8266, 0.708]
  receptacle_class: null
- name: counter_1
  center: [5.15, 3.68, 0.45]
  size: [0.6, 1.44, 0.9]
  yaw: 3.141592653589793
  kind: counter
  color: [0.9181, 0.8266, 0.708]
  receptacle_class: null
- name: counter_2
  center: [4.645, 4.1, 0.45]
  size: [0.6, 0.41, 0.9]
  yaw: -1.5707963267948966
  kind: counter
  color: [0.9181, 0.8266, 0.708]
  receptacle_class: null
- name: sink
  center: [4.04, 4.1, 0.41]
  size: [0.6, 0.8, 0.82]
  yaw: -1.5707963267948966
  kind: sink
  color: [0.72, 0.74, 0.77]
  receptacle_class: sink
- name: stove
  center: [3.34, 4.1, 0.45]
  size: [0.6, 0.6, 0.9]
  yaw: -1.5707963267948966
  kind: stove
  color: [0.16, 0.16, 0.17]
  receptacle_class: stove burner
- name: counter_3
  center: [2.66, 4.1, 0.45]
  size: [0.6, 0.76, 0.9]
  yaw: -1.5707963267948966
  kind: counter
  color: [0.9181, 0.8266, 0.708]
  receptacle_class: null
- name: counter_4
  center: [1.86, 4.1, 0.45]
  size: [0.6, 0.84, 0.9]
  yaw: -1.5707963267948966
  kind: counter
  color: [0.9181, 0.8266, 0.708]
  receptacle_class: null
- name: garbage_can
  center: [1.09, 4.17, 0.3]
  size: [0.4, 0.4, 0.6]
  yaw: -1.5707963267948966
  kind: garbage_can
  color: [0.3, 0.36, 0.32]
  receptacle_class: garbage can
- name: table
  center: [2.6196, 1.7767, 0.375]
  size: [1.27, 0.83, 0.75]
  yaw: 1.5707963267948966
  kind: table
  color: [0.58, 0.42, 0.26]
  receptacle_class: table top
containers:
- name: fridge
  center: [5.1, 1.07, 0.9]
  size: [0.7, 0.7, 1.8]
  yaw: 3.141592653589793
  kind: fridge
  wall: 0.05
  color: [0.93, 0.93, 0.95]
  door: {hinge: left, max_angle: 1.9, handle_z: 0.2}
  shelves: [0.9]
- name: cabinet_0
  center: [5.15, 1.72, 0.45]
  size: [0.6, 0.6, 0.9]
  yaw: 3.141592653589793
  kind: cabinet
  wall: 0.02
  color: [0.9181, 0.8266, 0.708]
  door: {hinge: left, max_angle: 1.9, handle_z: 0.3}
  shelves: [0.45]
- name: microwave
  center: [5.055, 2.36, 1.05]
  size: [0.35, 0.5, 0.3]
  yaw: 3.141592653589793
  kind: microwave
  wall: 0.02
  color: [0.22, 0.22, 0.24]
  door: {hinge: left, max_angle: 1.9, handle_z: 0.0}
  shelves: []
receptacles:
- name: fridge
  center: [5.1, 1.07, 1.3225]
  size: [0.59, 0.59, 0.845]
  yaw: 3.141592653589793
  kind: fridge
  container: fridge
- name: cabinet_0
  center: [5.15, 1.72, 0.6625]
  size: [0.55, 0.55, 0.425]
  yaw: 3.141592653589793
  kind: cabinet
  container: cabinet_0
- name: microwave
  center: [5.055, 2.36, 1.0475]
  size: [0.3, 0.45, 0.255]
  yaw: 3.141592653589793
  kind: microwave
  container: microwave
- name: sink
  center: [4.04, 4.1, 0.97]
  size: [0.48, 0.68, 0.3]
  yaw: -1.5707963267948966
  kind: sink
  container: null
- name: stove_burner
  center: [3.34, 4.1, 1.05]
  size: [0.48, 0.48, 0.3]
  yaw: -1.5707963267948966
  kind: stove burner
  container: null
- name: garbage_can
  center: [1.09, 4.17, 0.75]
  size: [0.34, 0.34, 0.3]
  yaw: -1.5707963267948966
  kind: garbage can
  container: null
- name: table_top
  center: [2.6196, 1.7767, 0.95]
  size: [1.17, 0.73, 0.4]
  yaw: 1.5707963267948966
  kind: table top
  container: null
habits:
  spoon: {cabinet_0: 0.7203, sink: 0.2225, garbage_can: 0.0144, table_top: 0.0428}
  potato: {stove_burner: 0.5878, cabinet_0: 0.2748, sink: 0.0766, garbage_can: 0.0282, table_top: 0.0326}
  fork: {cabinet_0: 0.5899, sink: 0.2146, garbage_can: 0.0142, table_top: 0.1813}
  plate: {table_top: 0.7003, microwave: 0.0636, sink: 0.2322, garbage_can: 0.0039}
  egg: {stove_burner: 0.7947, fridge: 0.1604, microwave: 0.0166, garbage_can: 0.0155, table_top: 0.0128}
  tomato: {sink: 0.8647, fridge: 0.0096, cabinet_0: 0.01, garbage_can: 0.0092, table_top: 0.1065}
  bowl: {sink: 0.582, cabinet_0: 0.3139, microwave: 0.0666, table_top: 0.0375}
  lettuce: {fridge: 0.8272, sink: 0.0727, garbage_can: 0.0371, table_top: 0.063}
  apple: {fridge: 0.5742, cabinet_0: 0.1338, garbage_can: 0.0409, table_top: 0.2511}
  knife: {table_top: 0.5797, cabinet_0: 0.3156, sink: 0.0532, stove_burner: 0.036, garbage_can: 0.0155}
  container: {microwave: 0.7804, cabinet_0: 0.0378, garbage_can: 0.0256, table_top: 0.1562}
  bread: {microwave: 0.7452, cabinet_0: 0.056, stove_burner: 0.0309, garbage_can: 0.05, table_top: 0.1179}
  mug: {sink: 0.6244, cabinet_0: 0.127, microwave: 0.0139, table_top: 0.2347}
