# An object instance of the semantic map, merged over frames (3D evidence for counting and containment).
int32 class_id
geometry_msgs/Point position
geometry_msgs/Vector3 extent
int32 observations
int32 inner_points
int32 in_view  # frames that had it in view, detected or not (counting needs enough detections of those)
float32 score
