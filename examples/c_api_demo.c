/* c_api_demo: the C API (optix/optix_c.h) in a plain C99 program. Tracks a list of binary PGM (P5) frames,
 * saves position "A" at the first frame, targets it from the middle of the list on, and prints one line per
 * frame: pose, status, mode and the guidance back to "A".
 *
 *   c_api_demo <calibration.yaml> <frame.pgm>...
 *
 * Every call returns an optix_error; optix_last_error() / optix_tracker_last_error() say why it failed.
 * Exit codes: 0 success, 1 usage error, 2 unusable calibration, 3 unreadable frame, 4 tracking call failed. */
#include <optix/optix_c.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Reads a binary 8-bit PGM; returns the pixels (free them) or NULL. */
static unsigned char* ReadPgm(const char* path, int* width, int* height) {
  FILE* file = fopen(path, "rb");
  unsigned char* pixels = NULL;
  int max_value = 0;
  char magic[3] = {0};
  if (file == NULL) return NULL;
  if (fscanf(file, "%2s", magic) == 1 && strcmp(magic, "P5") == 0) {
    int c;
    int values[3];
    int n = 0;
    while (n < 3) { /* width, height, maxval, skipping # comments */
      c = fgetc(file);
      if (c == EOF) break;
      if (c == '#') {
        while (c != '\n' && c != EOF) c = fgetc(file);
      } else if (c >= '0' && c <= '9') {
        ungetc(c, file);
        if (fscanf(file, "%d", &values[n]) != 1) break;
        ++n;
      }
    }
    if (n == 3) {
      *width = values[0];
      *height = values[1];
      max_value = values[2];
    }
    if (n == 3 && max_value > 0 && max_value < 256 && *width > 0 && *height > 0 && fgetc(file) != EOF) {
      const size_t size = (size_t)(*width) * (size_t)(*height);
      pixels = (unsigned char*)malloc(size);
      if (pixels != NULL && fread(pixels, 1, size, file) != size) {
        free(pixels);
        pixels = NULL;
      }
    }
  }
  fclose(file);
  return pixels;
}

int main(int argc, char** argv) {
  optix_tracker* tracker = NULL;
  optix_options options;
  optix_result result;
  optix_error error;
  int i, width = 0, height = 0, expected_width = 0, expected_height = 0;
  const int num_frames = argc - 2;
  double total_ms = 0.0;

  if (argc < 3) {
    fprintf(stderr, "usage: %s <calibration.yaml> <frame.pgm>...\n"
                    "Tracks the frames with the OPTIX C API (library %s, header %s).\n",
            argv[0], optix_version_string(), OPTIX_VERSION_STRING);
    return 1;
  }
  if (strcmp(optix_version_string(), OPTIX_VERSION_STRING) != 0) {
    fprintf(stderr, "warning: header version %s, library version %s\n", OPTIX_VERSION_STRING,
            optix_version_string());
  }

  optix_options_init(&options);
  options.position_tolerance_mm = 5.0; /* thesis tolerances (the defaults), spelled out */
  options.yaw_tolerance_deg = 3.1;
  error = optix_tracker_create(argv[1], &options, &tracker);
  if (error != OPTIX_OK) {
    fprintf(stderr, "%s\n", optix_last_error());
    return 2;
  }
  optix_tracker_image_size(tracker, &expected_width, &expected_height);

  printf("frame,x_mm,y_mm,yaw_deg,status,mode,inliers,target_dx_mm,target_dy_mm,target_dyaw_deg,on_target\n");
  for (i = 0; i < num_frames; ++i) {
    unsigned char* pixels = ReadPgm(argv[2 + i], &width, &height);
    if (pixels == NULL) {
      fprintf(stderr, "%s: not a readable 8-bit binary PGM (P5)\n", argv[2 + i]);
      optix_tracker_destroy(tracker);
      return 3;
    }
    if (i == 1) optix_tracker_save(tracker, "A"); /* applied before frame 1: the pose of frame 0 */
    if (i == num_frames / 2) optix_tracker_target(tracker, "A");
    /* Timestamps at 30 fps; a camera gives its own. The library checks the size against the calibration. */
    error = optix_tracker_process(tracker, pixels, width, height, width, (int64_t)i * 33333333, &result);
    free(pixels);
    if (error != OPTIX_OK) {
      fprintf(stderr, "%s: %s (%s)\n", argv[2 + i], optix_tracker_last_error(tracker), optix_error_name(error));
      optix_tracker_destroy(tracker);
      return 4;
    }
    total_ms += result.processing_ms;
    if (result.commands_failed > 0) fprintf(stderr, "%s", optix_tracker_command_messages(tracker));
    printf("%ld,%.3f,%.3f,%.4f,%s,%s,%d,%.3f,%.3f,%.4f,%d\n", (long)result.frame_index, result.x_mm, result.y_mm,
           result.yaw_deg, optix_status_name(result.status), optix_mode_name(result.mode), result.inliers,
           result.target_dx_mm, result.target_dy_mm, result.target_dyaw_deg, result.on_target);
  }
  fprintf(stderr, "%d frames (%d x %d px), %.2f ms per frame in the library, %d saved position(s), last frame %s\n",
          num_frames, expected_width, expected_height, total_ms / num_frames, optix_tracker_saved_count(tracker),
          result.has_target ? (result.on_target ? "on target" : "not on target") : "without target");
  optix_tracker_destroy(tracker);
  return 0;
}
