"""Camera service: a real camera (OpenCV device index) or a video file as the robot's
`camera/frame` source, with aligned depth (and optionally instances and poses) from image
sequences. Without depth it publishes zero depth (no return anywhere), which the safety
layer treats as no free space."""
