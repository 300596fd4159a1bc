# What a service is doing, published when it changes.
std_msgs/Header header
string service
string state
string detail
