# A packet of events from one event camera, in the wire encoding the driver produced.

std_msgs/Header header  # stamp: host time of the packet; frame_id: the camera frame
uint32 height           # sensor rows
uint32 width            # sensor columns

uint64 seq              # packet sequence number, to detect lost packets
uint64 time_base        # event ROS time = time_base + decoded event time
string encoding         # payload encoding, for example evt3 or mono
bool is_bigendian       # byte order of the payload words

uint8[] events
