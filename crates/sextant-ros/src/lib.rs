//! Live ROS 2 node (issue 7). Empty until the node lands; nothing here yet.
