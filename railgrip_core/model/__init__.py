"""Physics only: parameters, contact laws, the vehicle, drive, track and sensors, the one plant
(N >= 1 axles), its compiled loops, and `compose`, the one place a plant is built.  No files, no bags,
no ROS."""
