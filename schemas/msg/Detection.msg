# One detected object or receptacle: class, score, image box and 3D position/extent in the map frame.
int32 class_id
string class_name
float32 score
int32[4] box
geometry_msgs/Point position
geometry_msgs/Vector3 extent
int32 num_points
