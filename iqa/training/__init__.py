"""Training of the learned detector: frames rendered from the simulator, targets, loss, training, evaluation."""
