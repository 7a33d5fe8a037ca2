/* OPTIX C API: the optix::Tracker facade (tracker.hpp) behind opaque handles, for vendor applications written in
 * C, or in C#, Delphi or Python (ctypes) through a C ABI. C89/C99 compatible; link with optix::optix (C++
 * static libraries: link with a C++ driver, or add the C++ runtime).
 *
 * Units and frames as everywhere in OPTIX (docs/conventions.md): mm and degrees, world X right, Y forward, yaw
 * CCW seen from above; the pose is that of the C-arm base in the world frame (origin where tracking started or
 * was last reset). Guidance deltas are in the CURRENT base frame ("target_dx_mm > 0": move the base right).
 *
 * ERRORS: every function returns an optix_error code (OPTIX_OK == 0) or, for queries, a documented value.
 * No C++ exception ever crosses this boundary: each entry point catches everything and turns it into a code.
 * After a failure, optix_last_error() (per calling thread) and optix_tracker_last_error(handle) (per handle and
 * calling thread) return a one-line message, e.g. "calib.yaml: key 'camera_matrix': missing".
 *
 * THREADING: as optix::Tracker. optix_tracker_process() from one thread at a time (a capture/tracking thread);
 * the commands (save, target, untarget, delete, reset) and the queries (latest_result, saved positions) from any
 * thread, e.g. a UI thread. Commands are queued and applied between frames: at the start of the next
 * optix_tracker_process(), or at once by optix_tracker_apply_commands(). optix_tracker_destroy() must not run
 * concurrently with any other call on the same handle.
 *
 * LIFETIME of strings: const char* results are owned by the library. Messages from optix_last_error() and
 * optix_tracker_last_error() stay valid until the next failing call from the same thread (on that handle);
 * optix_tracker_command_messages() until the next process/apply call on the handle; name functions: forever.
 */
#ifndef OPTIX_OPTIX_C_H
#define OPTIX_OPTIX_C_H

#include "optix/version.hpp" /* OPTIX_VERSION_MAJOR/MINOR/PATCH, OPTIX_VERSION_STRING (C preprocessor only) */

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Version of this C API's ABI (struct layouts, function set). Raised with every incompatible change. */
#define OPTIX_C_API_VERSION 1

/** Longest saved-position name, bytes, including the terminating NUL. */
#define OPTIX_NAME_CAPACITY 64

/** Error codes. Stable numeric values: bindings may hard-code them. */
typedef enum optix_error {
  OPTIX_OK = 0,
  OPTIX_ERROR_INVALID_ARGUMENT = 1, /**< NULL pointer, bad option value, frame of the wrong size or stride */
  OPTIX_ERROR_CALIBRATION = 2,      /**< the calibration file cannot be read or is invalid */
  OPTIX_ERROR_FILE = 3,             /**< a points file cannot be read (missing, corrupt, other calibration) or written */
  OPTIX_ERROR_COMMAND = 4,          /**< a command was applied and failed (unknown name, save before any frame) */
  OPTIX_ERROR_OUT_OF_MEMORY = 5,
  OPTIX_ERROR_INTERNAL = 6          /**< any other failure inside the library (a bug: please report the message) */
} optix_error;

/** Tracking quality of a frame (optix::TrackStatus). */
typedef enum optix_status {
  OPTIX_STATUS_OK = 0,       /**< motion measured with full confidence */
  OPTIX_STATUS_DEGRADED = 1, /**< motion measured from few inliers or with a high residual; still accumulated */
  OPTIX_STATUS_LOST = 2      /**< no motion measured; the pose is held until the tracker re-acquires */
} optix_status;

/** Localization mode of a frame (optix::LocalizationMode, thesis section 2.2.4.3). */
typedef enum optix_mode {
  OPTIX_MODE_RELATIVE = 0, /**< accumulated frame-to-frame motion */
  OPTIX_MODE_ABSOLUTE = 1  /**< fixed against the active target's stored floor view this frame */
} optix_mode;

/** Frame-to-frame tracking algorithm (optix::TrackerMode). */
typedef enum optix_algorithm {
  OPTIX_ALGORITHM_OPTIX = 0, /**< rectified floor, robust rigid fit, photometric refinement (default) */
  OPTIX_ALGORITHM_THESIS = 1 /**< the thesis baseline pipeline */
} optix_algorithm;

/** Opaque tracker handle. */
typedef struct optix_tracker optix_tracker;

/** Tracker options. Always fill with optix_options_init() first, then change fields: new fields are appended in
 *  later versions and struct_size tells the library which ones the caller knows. */
typedef struct optix_options {
  uint32_t struct_size;          /**< sizeof(optix_options), set by optix_options_init */
  int algorithm;                 /**< optix_algorithm; default OPTIX_ALGORITHM_OPTIX */
  double position_tolerance_mm;  /**< on_target distance, > 0; default 5 mm (thesis) */
  double yaw_tolerance_deg;      /**< on_target yaw, in (0, 180]; default 3.1 degrees (thesis) */
  double activation_radius_mm;   /**< absolute mode within this distance of the target, > 0; default 30 mm */
  const char* points_path;       /**< NULL or "": none; else every change of the saved positions is written there
                                      atomically (not loaded: call optix_tracker_load_points). Copied on create. */
} optix_options;

/** The result of one frame. All poses in mm and degrees. */
typedef struct optix_result {
  int64_t frame_index;      /**< 0-based count of frames fed to this handle; -1 before the first */
  int64_t t_ns;             /**< the frame's timestamp as passed in */
  double x_mm;              /**< base pose in the world frame */
  double y_mm;
  double yaw_deg;           /**< (-180, 180] */
  int status;               /**< optix_status */
  int mode;                 /**< optix_mode */
  int localized;            /**< 0 after a loss or a restart with a loaded map, until relocalized */
  int inliers;              /**< frame-to-frame inliers of this frame */
  int loop_inliers;         /**< inliers of the absolute fix, 0 when none this frame */
  int features;             /**< floor features detected in this frame */
  double distance_mm;       /**< path length since start / reset */
  double rotation_deg;      /**< absolute rotation travelled since start / reset */
  double processing_ms;     /**< time spent inside the library on this frame */
  /* Guidance to the active target (thesis section 2.2.4.4), in the current base frame. */
  int has_target;                          /**< 0: no target; the target fields below are zero */
  char target_name[OPTIX_NAME_CAPACITY];   /**< NUL-terminated */
  double target_dx_mm;                     /**< target base position minus current, current base frame */
  double target_dy_mm;
  double target_dyaw_deg;                  /**< yaw still to turn, (-180, 180], > 0: CCW */
  double target_distance_mm;               /**< hypot(target_dx_mm, target_dy_mm) */
  double isocentre_dx_mm;                  /**< same for the imaging centre (lever arm from the calibration) */
  double isocentre_dy_mm;
  int on_target;                           /**< within the position and yaw tolerances */
  /* Commands applied before this frame (queued since the previous frame). */
  int commands_applied;
  int commands_failed;                     /**< details: optix_tracker_command_messages() */
  int quit_requested;                      /**< a quit command was submitted (optix_tracker_submit) */
} optix_result;

/* ---- Version ---- */

/** Version of the linked library, "MAJOR.MINOR.PATCH"; compare with OPTIX_VERSION_STRING of the header. */
const char* optix_version_string(void);
/** Components of the linked library's version; any pointer may be NULL. */
void optix_version(int* major, int* minor, int* patch);
/** OPTIX_C_API_VERSION the library was built with. */
int optix_c_api_version(void);

/* ---- Errors and names ---- */

/** Message of the last failure of any optix_* call on the calling thread; "" when none yet. Never NULL. */
const char* optix_last_error(void);
/** "ok", "invalid_argument", "calibration", "file", "command", "out_of_memory", "internal"; "unknown" else. */
const char* optix_error_name(int error);
/** "ok", "degraded", "lost"; "unknown" else. */
const char* optix_status_name(int status);
/** "relative", "absolute"; "unknown" else. */
const char* optix_mode_name(int mode);

/* ---- Lifetime ---- */

/** Fills *options with the defaults (and struct_size). No effect when options is NULL. */
void optix_options_init(optix_options* options);

/** Creates a tracker from an OPTIX calibration file (OpenCV YAML, see calibration_file.hpp).
 *  options NULL: defaults. On success *out receives the handle (release it with optix_tracker_destroy);
 *  on failure *out is set to NULL and optix_last_error() says why. */
optix_error optix_tracker_create(const char* calibration_path, const optix_options* options, optix_tracker** out);
/** Releases the handle; NULL is a no-op. */
void optix_tracker_destroy(optix_tracker* tracker);

/** Image size the calibration expects, px; any pointer may be NULL. */
optix_error optix_tracker_image_size(const optix_tracker* tracker, int* width, int* height);

/* ---- Frames ---- */

/** Applies the queued commands, then tracks one 8-bit grey frame and writes its result to *result.
 *  pixels: width x height bytes, row r starting at pixels + r * stride_bytes (stride_bytes >= width); copied,
 *  so the buffer may be reused as soon as the call returns. width and height must equal the calibration's
 *  image size (OPTIX_ERROR_INVALID_ARGUMENT otherwise, nothing tracked). t_ns: capture time, increasing.
 *  A frame whose tracking fails is still OPTIX_OK with result->status OPTIX_STATUS_LOST. */
optix_error optix_tracker_process(optix_tracker* tracker, const uint8_t* pixels, int width, int height,
                                  int stride_bytes, int64_t t_ns, optix_result* result);
/** Copy of the last frame's result (frame_index -1 before the first). Any thread. */
optix_error optix_tracker_latest_result(const optix_tracker* tracker, optix_result* result);

/* ---- Commands: any thread; queued, applied before the next frame (see THREADING) ---- */

/** Saves the current pose and floor view under name (1..OPTIX_NAME_CAPACITY-1 bytes, no line breaks). */
optix_error optix_tracker_save(optix_tracker* tracker, const char* name);
/** Guides to saved position name; near it the pose is fixed absolutely against its stored view. */
optix_error optix_tracker_target(optix_tracker* tracker, const char* name);
/** Stops guiding. */
optix_error optix_tracker_untarget(optix_tracker* tracker);
/** Forgets saved position name. */
optix_error optix_tracker_delete(optix_tracker* tracker, const char* name);
/** Re-zeroes the pose where the base stands: it reads (0, 0, 0) there; saved positions, map and target are kept,
 * moved into the new frame (the same places on the floor), so guidance to them goes on. */
optix_error optix_tracker_reset(optix_tracker* tracker);
/** Requests quit: the next result has quit_requested set (the caller stops feeding frames). */
optix_error optix_tracker_submit_quit(optix_tracker* tracker);

/** Applies the queued commands now (e.g. before the first frame or after the camera stopped). *failed (may be
 *  NULL) receives the number that failed; returns OPTIX_ERROR_COMMAND when any failed, with the first failure's
 *  message as the last error. */
optix_error optix_tracker_apply_commands(optix_tracker* tracker, int* failed);
/** Outcomes of the commands applied by the last optix_tracker_process / optix_tracker_apply_commands on this
 *  handle, one line each: "ok save 'A': saved 'A' at ..." or "failed target 'B': no saved position 'B'".
 *  "" when none. Never NULL. */
const char* optix_tracker_command_messages(optix_tracker* tracker);

/* ---- Saved positions ---- */

/** Number of saved positions, or -1 when tracker is NULL. Any thread. */
int optix_tracker_saved_count(const optix_tracker* tracker);
/** Saved position index (0 .. count-1, in save order): name copied into name (capacity OPTIX_NAME_CAPACITY,
 *  NUL-terminated; may be NULL), pose into x_mm, y_mm, yaw_deg (each may be NULL). */
optix_error optix_tracker_saved_position(const optix_tracker* tracker, int index, char* name, double* x_mm,
                                         double* y_mm, double* yaw_deg);

/** Replaces saved positions, map and target with those of a points file; OPTIX_ERROR_FILE when the file is
 *  missing, corrupt, of a newer version or of another calibration (then nothing changes). */
optix_error optix_tracker_load_points(optix_tracker* tracker, const char* path);
/** Writes saved positions, map and target to a points file atomically. */
optix_error optix_tracker_save_points(optix_tracker* tracker, const char* path);

/** Message of the last failure of a call on this handle from the calling thread; "" when none. Never NULL
 *  ("" also for a NULL handle: then see optix_last_error()). */
const char* optix_tracker_last_error(const optix_tracker* tracker);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* OPTIX_OPTIX_C_H */
