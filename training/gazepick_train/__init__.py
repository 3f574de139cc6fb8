"""Training and ONNX export of the gazepick Siamese matching network (Menendez et al. 2024, section 5)."""
