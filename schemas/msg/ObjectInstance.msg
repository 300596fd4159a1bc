# One object placed in the simulated home (sim truth: read by evaluation only).
string name
string cls
int32 label
string receptacle
geometry_msgs/Point position
float64 yaw
