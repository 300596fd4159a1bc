# Detections of one camera frame; header.stamp is the frame's sim time, header.frame_id "map".
std_msgs/Header header
string source
geometry_msgs/Pose camera_pose
Detection[] detections
