"""The processor's stages, one component per module, in pipeline order: frame_sync, window
(on line_buffers and line_memory), thresholder, candidate (score beside segment_test), nms and
keypoints."""
