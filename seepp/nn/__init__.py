"""What every model family's torch code shares: the device, the learning-rate schedule,
frames as tensors and crops of them."""
