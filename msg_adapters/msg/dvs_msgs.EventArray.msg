# A list of change-detection events from one camera.

std_msgs/Header header
uint32 height
uint32 width
Event[] events
