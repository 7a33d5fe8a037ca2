# Benchmarks: executables that print tables of measured figures (never timed tests).
