# Per-cell, per-class probabilities on a planar grid of the map frame.
# data holds float32 values laid out [class][row][col] for the classes listed in class_names
# (class index = position in class_names); coverage holds one byte per cell (1 = seen this task).
# tracks are the object instances that count by the map's own confirmation rule (live maps only);
# containment_margin is the slack (m) on a receptacle footprint its containment tests allow.
std_msgs/Header header
string kind
string home
uint32 tasks
float32 decay_lambda
string decay_mode
nav_msgs/MapMetaData info
string[] class_names
float32[] data
uint8[] coverage
ObjectTrack[] tracks
float32 containment_margin
