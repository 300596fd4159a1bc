"""The learned detector: training frames from the simulator, a YOLO-style network, training and evaluation."""
