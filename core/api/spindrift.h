/* Spindrift C API: embed the adaptive SPH engine in a game or another program.
 * Link libspindrift (find_package(spindrift) -> spindrift::spindrift); docs/embedding.md.
 *
 * Conventions
 *  - Every function returns an spd_status (SPD_OK = 0) unless stated otherwise. On any
 *    other status, spd_last_error() returns a message for the calling thread naming what
 *    was wrong (the scene key, file:line:col, the plugin file, ...) and what to do.
 *  - No C++ exception ever leaves this API; a null handle or null pointer argument is
 *    SPD_ERR_INVALID_ARGUMENT, never a crash.
 *  - Units are SI (m, s, kg); positions and velocities are float[3] per particle.
 *
 * Thread safety
 *  - Several worlds may exist in one process; they share nothing but the strategy
 *    registry and the plugins loaded into it.
 *  - A world handle must be used by one thread at a time: calls on the same world must
 *    not overlap (serialise them; the engine does not lock a world). Different worlds
 *    may be used from different threads at the same time (CPU worlds then share the
 *    cores through their OpenMP teams).
 *  - spd_world_create_*, spd_world_destroy and plugin loading take a process-wide lock
 *    and may be called from any thread.
 *  - spd_last_error() is per thread; the log callback is called on the thread that made
 *    the call that logs (it must be thread-safe if worlds are used from several threads).
 *  - OpenGL: the GL functions of this API must be called on the thread whose GL context
 *    is current, with that context current.
 */
#ifndef SPINDRIFT_H
#define SPINDRIFT_H

#include <stddef.h>
#include <stdint.h>

#if defined(_WIN32)
#define SPD_API __declspec(dllexport)
#else
#define SPD_API __attribute__((visibility("default")))
#endif

#ifdef __cplusplus
extern "C" {
#endif

#define SPD_API_VERSION 1 /* bumped on incompatible changes to this header */

typedef enum spd_status {
  SPD_OK = 0,
  SPD_ERR_INVALID_ARGUMENT = 1, /* null handle or pointer, bad enum, negative size */
  SPD_ERR_CONFIG = 2,           /* bad scene, key or value; unknown strategy; plugin problems */
  SPD_ERR_SIMULATION = 3,       /* the simulation blew up or exceeded its particle capacity */
  SPD_ERR_DEVICE = 4,           /* CUDA error, out of memory, no GPU for the CUDA backend */
  SPD_ERR_BUFFER_TOO_SMALL = 5, /* caller buffer too small; the needed size is reported */
  SPD_ERR_NOT_FOUND = 6,        /* a key that the scene does not set and has no known default */
  SPD_ERR_UNSUPPORTED = 7,      /* valid request this build or backend cannot do */
  SPD_ERR_INTERNAL = 8          /* anything else (a bug: please report the message) */
} spd_status;

typedef enum spd_backend { SPD_BACKEND_AUTO = 0, SPD_BACKEND_CPU = 1, SPD_BACKEND_CUDA = 2 } spd_backend;

typedef enum spd_log_level { SPD_LOG_DEBUG = 0, SPD_LOG_INFO = 1, SPD_LOG_WARNING = 2, SPD_LOG_ERROR = 3 } spd_log_level;

/* Host log sink: message is valid only during the call. */
typedef void (*spd_log_fn)(void* user, spd_log_level level, const char* message);

typedef struct spd_world spd_world; /* opaque */

typedef struct spd_create_options {
  uint32_t struct_size;            /* sizeof(spd_create_options); 0 with every other field
                                      zero = the defaults below (0 with a field set is
                                      SPD_ERR_INVALID_ARGUMENT: call spd_create_options_init) */
  spd_backend backend;             /* default SPD_BACKEND_AUTO: CUDA when a GPU is present */
  spd_log_fn log;                  /* default: none (silent) */
  void* log_user;
  const char* const* plugin_paths; /* files (loaded) or directories (searched for the
                                      scene's [plugins] load names), like --plugin-path;
                                      SPINDRIFT_PLUGIN_PATH is read as well */
  int32_t num_plugin_paths;
  double max_frame_time;           /* spd_world_advance clamps frame_time to this; default 0.25 s */
} spd_create_options;

/* Fills o with the defaults (struct_size set). */
SPD_API void spd_create_options_init(spd_create_options* o);

typedef struct spd_camera {
  double eye[3], target[3], up[3];
  double fov_y_deg;   /* vertical field of view, (1, 179) */
  int32_t width, height; /* image size in pixels, [16, 8192] */
} spd_camera;

typedef struct spd_stats {
  double time;              /* simulated time (s) */
  int64_t steps;            /* internal steps taken */
  int64_t particles;        /* live fluid particles */
  int64_t level0, level1;   /* per resolution level */
  int64_t splits, merges;   /* since the start */
  double max_density_error, mean_density_error, avg_neighbors, max_speed;
  double dt;                /* the fixed internal step (s) */
} spd_stats;

typedef struct spd_device_pointers {
  spd_backend backend;      /* CPU: host memory; CUDA: device memory of the current device */
  const float* position;    /* float[3] per particle */
  const float* velocity;    /* float[3] */
  const int8_t* level;
  const int64_t* id;
  const int8_t* state;      /* 2 = delete: with blend <= 0 the particle is gone */
  const float* blend;
  const int32_t* count;     /* number of entries in use, in the same memory space */
  int64_t capacity;         /* entries allocated */
} spd_device_pointers;

/* Resolves an OpenGL function by name: glfwGetProcAddress, SDL_GL_GetProcAddress,
 * eglGetProcAddress, ... The engine never links OpenGL itself. */
typedef void* (*spd_gl_get_proc)(const char* name);

/* --- library --------------------------------------------------------------------- */
SPD_API int32_t spd_api_version(void);          /* SPD_API_VERSION of the library */
SPD_API const char* spd_version_string(void);   /* "0.1.0" */
SPD_API const char* spd_status_name(spd_status s); /* "SPD_ERR_CONFIG", ... */
/* Message of the last failing call on this thread ("" if none). Valid until the next
 * failing call on this thread. */
SPD_API const char* spd_last_error(void);
/* Loads a plugin file into the process-wide strategy registry now (worlds created later
 * can use its strategies). Loading the same file again is a no-op. */
SPD_API spd_status spd_load_plugin(const char* path);

/* --- worlds ---------------------------------------------------------------------- */
/* Create from TOML text; name is used in messages in place of a file name. options may
 * be NULL. On failure *out is NULL. */
SPD_API spd_status spd_world_create_from_string(const char* toml, const char* name, const spd_create_options* options,
                                                spd_world** out);
SPD_API spd_status spd_world_create_from_file(const char* path, const spd_create_options* options, spd_world** out);
SPD_API void spd_world_destroy(spd_world* w); /* NULL is ignored */

/* Parameters by key path ("physics.gravity", "strategies.split.threshold").
 * value is TOML ("1.5", "[0, -9.81, 0]", "true", "\"poly6\""), as in --set.
 * The value is validated like the scene file (type, range, "did you mean"); keys that
 * may change while the world runs are physics.gravity (same up axis), physics.viscosity,
 * physics.artificial_viscosity, adaptivity.merge, adaptivity.decide_interval and
 * time.end; setting any other key is SPD_ERR_UNSUPPORTED (the message says to create a
 * new world). */
SPD_API spd_status spd_world_set_param(spd_world* w, const char* key_path, const char* value);
/* Writes the value as TOML text into buf (NUL-terminated). *needed (may be NULL) gets
 * the size including the NUL; with a too small buffer: SPD_ERR_BUFFER_TOO_SMALL. A size
 * query (buf NULL, buf_size 0, needed not NULL) returns SPD_OK with only *needed set. The
 * value is the one in effect: derived defaults (time.dt, physics.sound_speed, ...)
 * are reported even when the scene does not set them. */
SPD_API spd_status spd_world_get_param(spd_world* w, const char* key_path, char* buf, size_t buf_size, size_t* needed);

/* One internal step of the scene's fixed dt. */
SPD_API spd_status spd_world_step(spd_world* w);
/* Advance by a frame time with a fixed internal step: the frame time (clamped to
 * max_frame_time) is added to an accumulator and as many whole steps of dt as it holds
 * are taken; the rest is kept for the next call. *steps_taken (may be NULL) gets their
 * number, *alpha (may be NULL) the fraction of a step left in the accumulator, in
 * [0, 1), for interpolating the rendering. */
SPD_API spd_status spd_world_advance(spd_world* w, double frame_time, int32_t* steps_taken, double* alpha);
SPD_API spd_status spd_world_time(spd_world* w, double* time, int64_t* steps);
SPD_API spd_status spd_world_stats(spd_world* w, spd_stats* out);

/* Camera: the scene's [camera] (with its keyframes) until set; the surface detector and
 * camera-dependent strategies follow it at the next step. */
SPD_API spd_status spd_world_set_camera(spd_world* w, const spd_camera* c);
SPD_API spd_status spd_world_get_camera(spd_world* w, spd_camera* c);
SPD_API spd_status spd_world_clear_camera(spd_world* w); /* back to the scene camera */

/* Particles (host copies). count: live particles now. read_particles copies up to
 * capacity particles into the caller's arrays (any of them may be NULL to skip it):
 * position and velocity float[3 * capacity], level int8[capacity], id int64[capacity];
 * *count gets the number of live particles. capacity < count: SPD_ERR_BUFFER_TOO_SMALL
 * and nothing is copied. The order is the engine's (it changes every step); use id. */
SPD_API spd_status spd_world_particle_count(spd_world* w, int64_t* count);
SPD_API spd_status spd_world_read_particles(spd_world* w, float* position, float* velocity, int8_t* level, int64_t* id,
                                            int64_t capacity, int64_t* count);
/* The engine's own arrays, valid until the next step/advance; see spd_device_pointers. */
SPD_API spd_status spd_world_device_pointers(spd_world* w, spd_device_pointers* out);

/* OpenGL: register a buffer object the engine fills with one vec4 per live particle,
 * (x, y, z, level), tightly packed, count = spd_world_gl_vertex_count(). It is refilled
 * by spd_world_gl_update() (call it after advance, with the context current). The
 * buffer is (re)allocated with glBufferData(GL_ARRAY_BUFFER, ..., GL_STREAM_DRAW).
 * Upload path: the particles are copied to the host and uploaded (CPU and CUDA
 * backends; CUDA-GL interop without the host copy is not implemented). get_proc must
 * resolve glBindBuffer, glBufferData and glGetIntegerv. buffer = 0 unregisters. */
SPD_API spd_status spd_world_gl_register_buffer(spd_world* w, spd_gl_get_proc get_proc, uint32_t buffer);
SPD_API spd_status spd_world_gl_update(spd_world* w);
SPD_API spd_status spd_world_gl_vertex_count(spd_world* w, int64_t* count);

#ifdef __cplusplus
}
#endif

#endif /* SPINDRIFT_H */
