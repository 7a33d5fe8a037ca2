/* The C API (optix_c.h) from a C99 program: version, error paths (bad calibration path, NULL handle, wrong frame
 * size and stride, bad names and options, commands that fail, missing and corrupt points files), then tracking
 * of rendered frames against the known motion, save / target / guidance back to on_target, points persistence
 * into a second handle, reset and quit. Exit code 0 when every check passes; each failure prints its line. */
#include "optix/optix_c.h"

#include "c_api_test_scene.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int g_checks = 0;
static int g_failures = 0;

#define CHECK(condition)                                                          \
  do {                                                                            \
    ++g_checks;                                                                   \
    if (!(condition)) {                                                           \
      ++g_failures;                                                               \
      fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #condition); \
    }                                                                             \
  } while (0)

/* Fatal: the rest of the test cannot run. Evaluates condition once (it may be a call with effects). */
#define REQUIRE(condition)                                                       \
  do {                                                                           \
    const int required_ok = (condition) ? 1 : 0;                                 \
    ++g_checks;                                                                  \
    if (!required_ok) {                                                          \
      ++g_failures;                                                              \
      fprintf(stderr, "%s:%d: REQUIRE failed: %s\n", __FILE__, __LINE__, #condition); \
      fprintf(stderr, "last error: %s\n", optix_last_error());                   \
      scene_cleanup();                                                           \
      return 1;                                                                  \
    }                                                                            \
  } while (0)

static int Contains(const char* text, const char* part) { return text != NULL && strstr(text, part) != NULL; }

static void TestVersion(void) {
  int major = -1, minor = -1, patch = -1;
  char expected[32];
  optix_version(&major, &minor, &patch);
  CHECK(major == OPTIX_VERSION_MAJOR);
  CHECK(minor == OPTIX_VERSION_MINOR);
  CHECK(patch == OPTIX_VERSION_PATCH);
  CHECK(strcmp(optix_version_string(), OPTIX_VERSION_STRING) == 0);
  sprintf(expected, "%d.%d.%d", major, minor, patch);
  CHECK(strcmp(optix_version_string(), expected) == 0);
  CHECK(OPTIX_VERSION == major * 10000 + minor * 100 + patch);
  CHECK(optix_c_api_version() == OPTIX_C_API_VERSION);
  optix_version(NULL, NULL, NULL); /* NULL pointers are allowed */
  CHECK(strcmp(optix_error_name(OPTIX_ERROR_CALIBRATION), "calibration") == 0);
  CHECK(strcmp(optix_error_name(99), "unknown") == 0);
  CHECK(strcmp(optix_status_name(OPTIX_STATUS_LOST), "lost") == 0);
  CHECK(strcmp(optix_mode_name(OPTIX_MODE_ABSOLUTE), "absolute") == 0);
}

static void TestCreateErrors(const char* calibration_path, const char* missing_path) {
  optix_tracker* tracker = (optix_tracker*)1; /* must be overwritten with NULL */
  optix_options options;

  CHECK(optix_tracker_create(missing_path, NULL, &tracker) == OPTIX_ERROR_CALIBRATION);
  CHECK(tracker == NULL);
  CHECK(Contains(optix_last_error(), missing_path));

  CHECK(optix_tracker_create(NULL, NULL, &tracker) == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(Contains(optix_last_error(), "calibration_path"));
  CHECK(optix_tracker_create(calibration_path, NULL, NULL) == OPTIX_ERROR_INVALID_ARGUMENT);

  optix_options_init(&options);
  CHECK(options.struct_size == sizeof(optix_options));
  CHECK(options.position_tolerance_mm == 5.0);
  CHECK(fabs(options.yaw_tolerance_deg - 3.1) < 1e-12);
  options.position_tolerance_mm = -1.0;
  CHECK(optix_tracker_create(calibration_path, &options, &tracker) == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(tracker == NULL);
  CHECK(Contains(optix_last_error(), "position_tolerance_mm"));

  optix_options_init(&options);
  options.algorithm = 7;
  CHECK(optix_tracker_create(calibration_path, &options, &tracker) == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(Contains(optix_last_error(), "algorithm"));

  memset(&options, 0, sizeof(options)); /* not initialized: struct_size 0 */
  CHECK(optix_tracker_create(calibration_path, &options, &tracker) == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(Contains(optix_last_error(), "optix_options_init"));
}

static void TestNullHandle(void) {
  unsigned char pixel = 0;
  optix_result result;
  int failed = 5;
  CHECK(optix_tracker_process(NULL, &pixel, 1, 1, 1, 0, &result) == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(Contains(optix_last_error(), "NULL"));
  CHECK(optix_tracker_latest_result(NULL, &result) == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(optix_tracker_save(NULL, "a") == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(optix_tracker_target(NULL, "a") == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(optix_tracker_untarget(NULL) == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(optix_tracker_reset(NULL) == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(optix_tracker_apply_commands(NULL, &failed) == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(failed == 0);
  CHECK(optix_tracker_load_points(NULL, "x.json") == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(optix_tracker_save_points(NULL, "x.json") == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(optix_tracker_saved_count(NULL) == -1);
  CHECK(optix_tracker_image_size(NULL, NULL, NULL) == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(strcmp(optix_tracker_last_error(NULL), "") == 0);
  CHECK(strcmp(optix_tracker_command_messages(NULL), "") == 0);
  optix_tracker_destroy(NULL); /* no-op */
}

/* Truth of frame k relative to frame 0 (the world origin), mm and degrees. */
static void Truth(int k, double* x_mm, double* y_mm, double* yaw_deg) { scene_true_pose(k, x_mm, y_mm, yaw_deg); }

int main(void) {
  char calibration_path[1024], missing_path[1024], points_path[1024], corrupt_path[1024];
  const int stride = SCENE_WIDTH + 16; /* padded rows: the stride must be honoured */
  unsigned char* pixels = (unsigned char*)calloc((size_t)stride * SCENE_HEIGHT, 1);
  optix_tracker* tracker = NULL;
  optix_tracker* restored = NULL;
  optix_result result;
  int width = 0, height = 0, failed = 0, k;
  double x, y, yaw, previous_distance, dx_world, dy_world, c, s;
  int absolute_seen = 0;
  char name[OPTIX_NAME_CAPACITY];
  char long_name[OPTIX_NAME_CAPACITY + 8];
  FILE* corrupt;

  REQUIRE(pixels != NULL);
  REQUIRE(scene_temp_path("calib.yaml", calibration_path, sizeof calibration_path) == 0);
  REQUIRE(scene_temp_path("missing.yaml", missing_path, sizeof missing_path) == 0);
  REQUIRE(scene_temp_path("points.json", points_path, sizeof points_path) == 0);
  REQUIRE(scene_temp_path("corrupt.json", corrupt_path, sizeof corrupt_path) == 0);
  REQUIRE(scene_write_calibration(calibration_path) == 0);

  TestVersion();
  TestCreateErrors(calibration_path, missing_path);
  TestNullHandle();

  REQUIRE(optix_tracker_create(calibration_path, NULL, &tracker) == OPTIX_OK);
  REQUIRE(tracker != NULL);
  CHECK(optix_tracker_image_size(tracker, &width, &height) == OPTIX_OK);
  CHECK(width == SCENE_WIDTH && height == SCENE_HEIGHT);
  CHECK(optix_tracker_latest_result(tracker, &result) == OPTIX_OK);
  CHECK(result.frame_index == -1);

  /* Wrong frame size and stride: refused, nothing tracked, the message says what was expected. */
  REQUIRE(scene_render_frame(0, pixels, stride) == 0);
  CHECK(optix_tracker_process(tracker, pixels, SCENE_WIDTH - 1, SCENE_HEIGHT, stride, 0, &result) ==
        OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(Contains(optix_tracker_last_error(tracker), "320 x 240"));
  CHECK(Contains(optix_last_error(), "319 x 240"));
  CHECK(optix_tracker_process(tracker, pixels, SCENE_WIDTH, SCENE_HEIGHT, SCENE_WIDTH - 1, 0, &result) ==
        OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(Contains(optix_tracker_last_error(tracker), "stride"));
  CHECK(optix_tracker_process(tracker, NULL, SCENE_WIDTH, SCENE_HEIGHT, stride, 0, &result) ==
        OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(optix_tracker_process(tracker, pixels, SCENE_WIDTH, SCENE_HEIGHT, stride, 0, NULL) ==
        OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(optix_tracker_latest_result(tracker, &result) == OPTIX_OK);
  CHECK(result.frame_index == -1);

  /* Bad names are refused at once; a save before any frame fails when applied. */
  CHECK(optix_tracker_save(tracker, "") == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(optix_tracker_save(tracker, NULL) == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(optix_tracker_save(tracker, "two\nlines") == OPTIX_ERROR_INVALID_ARGUMENT);
  memset(long_name, 'a', sizeof long_name - 1);
  long_name[sizeof long_name - 1] = '\0';
  CHECK(optix_tracker_save(tracker, long_name) == OPTIX_ERROR_INVALID_ARGUMENT);
  CHECK(Contains(optix_tracker_last_error(tracker), "longer than"));
  CHECK(optix_tracker_save(tracker, "too_early") == OPTIX_OK);
  CHECK(optix_tracker_apply_commands(tracker, &failed) == OPTIX_ERROR_COMMAND);
  CHECK(failed == 1);
  CHECK(Contains(optix_tracker_command_messages(tracker), "failed save 'too_early'"));
  CHECK(Contains(optix_tracker_last_error(tracker), "too_early"));
  CHECK(optix_tracker_saved_count(tracker) == 0);

  /* Relative tracking out to frame 20; "start" saved before frame 1 (the pose of frame 0). */
  for (k = 0; k <= 20; ++k) {
    if (k == 1) CHECK(optix_tracker_save(tracker, "start") == OPTIX_OK);
    REQUIRE(scene_render_frame(k, pixels, stride) == 0);
    REQUIRE(optix_tracker_process(tracker, pixels, SCENE_WIDTH, SCENE_HEIGHT, stride, (int64_t)k * 33333333,
                                  &result) == OPTIX_OK);
    CHECK(result.frame_index == k);
    CHECK(result.t_ns == (int64_t)k * 33333333);
    CHECK(result.status != OPTIX_STATUS_LOST);
    CHECK(result.commands_applied == (k == 1 ? 1 : 0));
    CHECK(result.commands_failed == 0);
    if (k == 1) CHECK(Contains(optix_tracker_command_messages(tracker), "ok save 'start'"));
  }
  Truth(20, &x, &y, &yaw);
  printf("frame 20: tracked (%.3f, %.3f) mm %.3f deg, truth (%.3f, %.3f) mm %.3f deg, %d inliers\n", result.x_mm,
         result.y_mm, result.yaw_deg, x, y, yaw, result.inliers);
  CHECK(fabs(result.x_mm - x) < 0.5);
  CHECK(fabs(result.y_mm - y) < 0.5);
  CHECK(fabs(result.yaw_deg - yaw) < 0.1);
  CHECK(result.mode == OPTIX_MODE_RELATIVE);
  CHECK(result.inliers > 20);
  CHECK(result.distance_mm > 35.0);
  CHECK(result.has_target == 0);

  CHECK(optix_tracker_saved_count(tracker) == 1);
  CHECK(optix_tracker_saved_position(tracker, 0, name, &x, &y, &yaw) == OPTIX_OK);
  CHECK(strcmp(name, "start") == 0);
  CHECK(fabs(x) < 0.01 && fabs(y) < 0.01 && fabs(yaw) < 0.01);
  CHECK(optix_tracker_saved_position(tracker, 1, name, &x, &y, &yaw) == OPTIX_ERROR_INVALID_ARGUMENT);

  /* Target "start" (an unknown name fails and keeps it) and drive back: guidance shrinks to on_target. */
  CHECK(optix_tracker_target(tracker, "start") == OPTIX_OK);
  CHECK(optix_tracker_target(tracker, "nowhere") == OPTIX_OK);
  REQUIRE(scene_render_frame(21, pixels, stride) == 0);
  REQUIRE(optix_tracker_process(tracker, pixels, SCENE_WIDTH, SCENE_HEIGHT, stride, 21LL * 33333333, &result) ==
          OPTIX_OK);
  CHECK(result.commands_applied == 2);
  CHECK(result.commands_failed == 1);
  CHECK(Contains(optix_tracker_command_messages(tracker), "failed target 'nowhere'"));
  REQUIRE(result.has_target);
  CHECK(strcmp(result.target_name, "start") == 0);
  /* The guidance is the vector to the target in the current base frame: R(-yaw) * (target - current). */
  Truth(21, &x, &y, &yaw);
  dx_world = -x;
  dy_world = -y;
  c = cos(yaw * 3.14159265358979323846 / 180.0);
  s = sin(yaw * 3.14159265358979323846 / 180.0);
  CHECK(fabs(result.target_dx_mm - (c * dx_world + s * dy_world)) < 1.0);
  CHECK(fabs(result.target_dy_mm - (-s * dx_world + c * dy_world)) < 1.0);
  CHECK(fabs(result.target_dyaw_deg + yaw) < 0.2);
  CHECK(fabs(result.target_distance_mm - hypot(result.target_dx_mm, result.target_dy_mm)) < 1e-9);
  CHECK(!result.on_target);
  previous_distance = result.target_distance_mm;
  for (k = 22; k < SCENE_FRAMES; ++k) {
    REQUIRE(scene_render_frame(k, pixels, stride) == 0);
    REQUIRE(optix_tracker_process(tracker, pixels, SCENE_WIDTH, SCENE_HEIGHT, stride, (int64_t)k * 33333333,
                                  &result) == OPTIX_OK);
    CHECK(result.has_target);
    CHECK(result.target_distance_mm < previous_distance + 0.5);
    previous_distance = result.target_distance_mm;
    if (result.mode == OPTIX_MODE_ABSOLUTE) absolute_seen = 1;
  }
  printf("back at the start: guidance (%.3f, %.3f) mm %.3f deg, on_target %d, mode %s\n", result.target_dx_mm,
         result.target_dy_mm, result.target_dyaw_deg, result.on_target, optix_mode_name(result.mode));
  CHECK(result.on_target);
  CHECK(result.target_distance_mm < 1.0);
  CHECK(fabs(result.x_mm) < 1.0 && fabs(result.y_mm) < 1.0);
  CHECK(absolute_seen);
  CHECK(optix_tracker_latest_result(tracker, &result) == OPTIX_OK);
  CHECK(result.frame_index == SCENE_FRAMES - 1);

  /* Points persistence: save, restore into a second handle; missing and corrupt files are refused. */
  CHECK(optix_tracker_save_points(tracker, points_path) == OPTIX_OK);
  REQUIRE(optix_tracker_create(calibration_path, NULL, &restored) == OPTIX_OK);
  CHECK(optix_tracker_load_points(restored, missing_path) == OPTIX_ERROR_FILE);
  CHECK(Contains(optix_tracker_last_error(restored), missing_path));
  corrupt = fopen(corrupt_path, "w");
  REQUIRE(corrupt != NULL);
  fputs("{\"format\": \"optix-points\", \"version\": 1, \"body\": ", corrupt);
  fclose(corrupt);
  CHECK(optix_tracker_load_points(restored, corrupt_path) == OPTIX_ERROR_FILE);
  CHECK(Contains(optix_tracker_last_error(restored), "corrupt.json"));
  CHECK(optix_tracker_saved_count(restored) == 0);
  CHECK(optix_tracker_load_points(restored, points_path) == OPTIX_OK);
  CHECK(optix_tracker_saved_count(restored) == 1);
  CHECK(optix_tracker_saved_position(restored, 0, name, NULL, NULL, NULL) == OPTIX_OK);
  CHECK(strcmp(name, "start") == 0);
  optix_tracker_destroy(restored);

  /* Untarget, delete, reset, quit. */
  CHECK(optix_tracker_untarget(tracker) == OPTIX_OK);
  CHECK(optix_tracker_delete(tracker, "start") == OPTIX_OK);
  CHECK(optix_tracker_reset(tracker) == OPTIX_OK);
  CHECK(optix_tracker_apply_commands(tracker, &failed) == OPTIX_OK);
  CHECK(failed == 0);
  CHECK(optix_tracker_saved_count(tracker) == 0);
  CHECK(optix_tracker_submit_quit(tracker) == OPTIX_OK);
  /* The base rests where reset was pressed (frame 40 again): reset re-zeroed the pose there, the distance
   * travelled restarts, and the pose stays localized. */
  REQUIRE(scene_render_frame(SCENE_FRAMES - 1, pixels, stride) == 0);
  REQUIRE(optix_tracker_process(tracker, pixels, SCENE_WIDTH, SCENE_HEIGHT, stride, 41LL * 33333333, &result) ==
          OPTIX_OK);
  CHECK(result.quit_requested);
  CHECK(!result.has_target);
  printf("after reset: (%.3f, %.3f) mm %.3f deg, localized %d\n", result.x_mm, result.y_mm, result.yaw_deg,
         result.localized);
  CHECK(result.localized);
  CHECK(fabs(result.x_mm) < 0.5 && fabs(result.y_mm) < 0.5 && fabs(result.yaw_deg) < 0.05);
  CHECK(result.distance_mm < 0.5);

  optix_tracker_destroy(tracker);
  free(pixels);
  scene_cleanup();
  printf("test_c_api: %d checks, %d failures\n", g_checks, g_failures);
  return g_failures == 0 ? 0 : 1;
}
