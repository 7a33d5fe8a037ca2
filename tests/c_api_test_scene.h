/* Test scene for test_c_api.c, implemented in C++ (c_api_test_scene.cpp) on the floor simulator: a small camera
 * written as a calibration file, and frames rendered along a known motion, so the C test can check the C API
 * against ground truth without any C++ in the test itself. */
#ifndef OPTIX_TESTS_C_API_TEST_SCENE_H
#define OPTIX_TESTS_C_API_TEST_SCENE_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Image size of the scene camera, px. */
#define SCENE_WIDTH 320
#define SCENE_HEIGHT 240
/* Frames 0..SCENE_FRAMES-1: out 20 steps of 2 mm, 0.5 mm and 0.25 degrees, then back; frame k and 40 - k share
 * a pose. */
#define SCENE_FRAMES 41

/* A fresh temporary path ending in name (the directory is created; removed by scene_cleanup). Returns 0 on
 * success. */
int scene_temp_path(const char* name, char* path, size_t capacity);
/* Writes the scene camera as an OPTIX calibration file. Returns 0 on success. */
int scene_write_calibration(const char* path);
/* True base pose of frame k (world frame = frame 0), mm and degrees. */
void scene_true_pose(int k, double* x_mm, double* y_mm, double* yaw_deg);
/* Renders frame k (seeded, deterministic) into pixels with the given row stride (>= SCENE_WIDTH). Returns 0 on
 * success. */
int scene_render_frame(int k, unsigned char* pixels, int stride_bytes);
/* Removes the temporary directory. */
void scene_cleanup(void);

#ifdef __cplusplus
}
#endif

#endif
