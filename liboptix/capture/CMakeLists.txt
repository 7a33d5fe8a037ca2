# optix_capture: frame sources (files, image sequences, V4L2, Aravis).
