# All TOA ranges of one epoch. header.stamp is the epoch time; header.frame_id is the frame in which the base
# station positions are given (the map frame).
std_msgs/Header header
ToaRange[] ranges
