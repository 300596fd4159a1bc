# Ground truth of the simulation at one instant (evaluation only, never read by the robot's services).
std_msgs/Header header
string scene_name
int64 arrangement_seed
geometry_msgs/Pose robot_pose
ObjectInstance[] objects
string[] door_names
float64[] door_angles
