/* The C API, tested from C: two worlds (from a string and from a file), stepping and
 * the advance accumulator, particle readout and device pointers, parameters by key path,
 * the camera, a plugin loaded through libspindrift, two worlds stepped from two threads,
 * and errors (bad TOML, bad key, bad value, null handles, small buffers) that come back
 * as codes and messages, never as crashes. Exit status = number of failed checks. */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "spindrift.h"

static int g_failures = 0, g_checks = 0;
/* "test_api cuda" (ctest test_api_cuda, label gpu) runs everything on the CUDA backend. */
static spd_backend g_backend = SPD_BACKEND_CPU;
#define CHECK(cond, ...)                                              \
  do {                                                                \
    ++g_checks;                                                       \
    if (!(cond)) {                                                    \
      ++g_failures;                                                   \
      fprintf(stderr, "%s:%d: CHECK(%s) failed: ", __FILE__, __LINE__, #cond); \
      fprintf(stderr, __VA_ARGS__);                                   \
      fprintf(stderr, "\n");                                          \
    }                                                                 \
  } while (0)
#define CONTAINS(hay, needle) (strstr((hay), (needle)) != NULL)

static const char* kScene =
    "[scene]\nname = \"api_box\"\n"
    "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [0.3, 0.3, 0.3]\n"
    "[resolution]\nspacing = 0.02\n"
    "[[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.1, 0.1, 0.1]\n"
    "[physics]\nsound_speed = 10.0\nviscosity = 0.01\n"
    "[time]\nend = 5.0\n";

/* Log sink: remembers the last info message and counts warnings. */
typedef struct {
  char last_info[512];
  int warnings, errors;
} LogState;
static void log_sink(void* user, spd_log_level lv, const char* msg) {
  LogState* s = (LogState*)user;
  if (lv == SPD_LOG_INFO) snprintf(s->last_info, sizeof s->last_info, "%s", msg);
  if (lv == SPD_LOG_WARNING) ++s->warnings;
  if (lv == SPD_LOG_ERROR) ++s->errors;
}

static double get_double(spd_world* w, const char* key) {
  char buf[64];
  spd_status s = spd_world_get_param(w, key, buf, sizeof buf, NULL);
  CHECK(s == SPD_OK, "get %s: %s", key, spd_last_error());
  return strtod(buf, NULL);
}

static spd_world* create(const char* toml, spd_create_options* opt) {
  spd_world* w = NULL;
  spd_status s = spd_world_create_from_string(toml, "api_box", opt, &w);
  CHECK(s == SPD_OK && w, "create: %s %s", spd_status_name(s), spd_last_error());
  return w;
}

static void* step_many(void* p) {
  spd_world* w = (spd_world*)p;
  for (int i = 0; i < 20; ++i)
    if (spd_world_step(w) != SPD_OK) return (void*)1;
  return NULL;
}

static void test_errors(void) {
  spd_world* w = (spd_world*)0x1;
  spd_status s = spd_world_create_from_string("[domain\nmin = 1", "broken.toml", NULL, &w);
  CHECK(s == SPD_ERR_CONFIG, "bad TOML gives %s", spd_status_name(s));
  CHECK(w == NULL, "out is NULL after a failure");
  CHECK(CONTAINS(spd_last_error(), "broken.toml:1"), "message names file:line: %s", spd_last_error());

  char bad_key[2048];
  /* a misspelt key in a table of its own ([physics] again would be a TOML error) */
  snprintf(bad_key, sizeof bad_key, "%s[adaptivity]\nenabeld = true\n", kScene);
  s = spd_world_create_from_string(bad_key, "bad_key.toml", NULL, &w);
  CHECK(s == SPD_ERR_CONFIG, "unknown key gives %s", spd_status_name(s));
  CHECK(CONTAINS(spd_last_error(), "adaptivity.enabeld"), "message names the key: %s", spd_last_error());
  CHECK(CONTAINS(spd_last_error(), "did you mean 'enabled'"), "and suggests: %s", spd_last_error());

  char bad_value[2048];
  snprintf(bad_value, sizeof bad_value, "%s[adaptivity]\ndelta_lambda = 5.0\n", kScene);
  s = spd_world_create_from_string(bad_value, "bad_value.toml", NULL, &w);
  CHECK(s == SPD_ERR_CONFIG && CONTAINS(spd_last_error(), "adaptivity.delta_lambda"), "range: %s",
        spd_last_error());

  char bad_strategy[2048];
  snprintf(bad_strategy, sizeof bad_strategy, "%s[strategies.split]\ntype = \"nope\"\n", kScene);
  s = spd_world_create_from_string(bad_strategy, "bad_strategy.toml", NULL, &w);
  CHECK(s == SPD_ERR_CONFIG && CONTAINS(spd_last_error(), "Available:"), "unknown strategy: %s", spd_last_error());

  s = spd_world_create_from_file("/nonexistent/scene.toml", NULL, &w);
  CHECK(s == SPD_ERR_CONFIG && CONTAINS(spd_last_error(), "/nonexistent/scene.toml"), "missing file: %s",
        spd_last_error());

  /* Null handles and pointers. */
  CHECK(spd_world_step(NULL) == SPD_ERR_INVALID_ARGUMENT, "step(NULL)");
  CHECK(CONTAINS(spd_last_error(), "spd_world_step") && CONTAINS(spd_last_error(), "NULL"), "%s", spd_last_error());
  CHECK(spd_world_advance(NULL, 0.01, NULL, NULL) == SPD_ERR_INVALID_ARGUMENT, "advance(NULL)");
  CHECK(spd_world_read_particles(NULL, NULL, NULL, NULL, NULL, 0, NULL) == SPD_ERR_INVALID_ARGUMENT, "read(NULL)");
  CHECK(spd_world_set_param(NULL, "physics.viscosity", "1") == SPD_ERR_INVALID_ARGUMENT, "set(NULL)");
  CHECK(spd_world_get_param(NULL, "time.dt", NULL, 0, NULL) == SPD_ERR_INVALID_ARGUMENT, "get(NULL)");
  CHECK(spd_world_set_camera(NULL, NULL) == SPD_ERR_INVALID_ARGUMENT, "set_camera(NULL)");
  CHECK(spd_world_stats(NULL, NULL) == SPD_ERR_INVALID_ARGUMENT, "stats(NULL)");
  CHECK(spd_world_device_pointers(NULL, NULL) == SPD_ERR_INVALID_ARGUMENT, "device_pointers(NULL)");
  CHECK(spd_world_gl_update(NULL) == SPD_ERR_INVALID_ARGUMENT, "gl_update(NULL)");
  CHECK(spd_world_create_from_string(NULL, NULL, NULL, &w) == SPD_ERR_INVALID_ARGUMENT, "create(NULL text)");
  CHECK(spd_world_create_from_string(kScene, NULL, NULL, NULL) == SPD_ERR_INVALID_ARGUMENT, "create(out NULL)");
  CHECK(spd_load_plugin("/nonexistent/libx.so") == SPD_ERR_CONFIG &&
            CONTAINS(spd_last_error(), "/nonexistent/libx.so"), "missing plugin: %s", spd_last_error());
  /* Options with fields set but no struct_size would lose the fields: refused, naming the fix. */
  {
    spd_create_options zeroed;
    memset(&zeroed, 0, sizeof zeroed);
    CHECK(spd_world_create_from_string(kScene, NULL, &zeroed, &w) == SPD_OK && w, "all-zero options are the defaults");
    spd_world_destroy(w);
    w = NULL;
    zeroed.backend = SPD_BACKEND_CPU;
    CHECK(spd_world_create_from_string(kScene, NULL, &zeroed, &w) == SPD_ERR_INVALID_ARGUMENT && !w &&
              CONTAINS(spd_last_error(), "spd_create_options_init"),
          "struct_size 0 with a field set: %s", spd_last_error());
  }
  spd_world_destroy(NULL); /* ignored */
  CHECK(!strcmp(spd_status_name(SPD_ERR_BUFFER_TOO_SMALL), "SPD_ERR_BUFFER_TOO_SMALL"), "status name");
}

static void test_world(const char* scene_file) {
  LogState log = {{0}, 0, 0};
  spd_create_options opt;
  spd_create_options_init(&opt);
  opt.backend = g_backend;
  opt.log = log_sink;
  opt.log_user = &log;
  spd_world* a = create(kScene, &opt);
  if (!a) return;
  CHECK(CONTAINS(log.last_info, "api_box") && CONTAINS(log.last_info, g_backend == SPD_BACKEND_CPU ? "cpu" : "cuda"),
        "creation is logged: %s", log.last_info);

  /* World B from a file, with another gravity and a short max frame time. */
  spd_create_options optb = opt;
  const double dt = get_double(a, "time.dt");
  CHECK(dt > 0 && dt < 1e-2, "dt = %g", dt);
  optb.max_frame_time = 3.5 * dt;
  spd_world* b = NULL;
  spd_status s = spd_world_create_from_file(scene_file, &optb, &b);
  CHECK(s == SPD_OK && b, "create from file: %s", spd_last_error());
  if (!b) return;
  CHECK(fabs(get_double(b, "time.dt") - dt) < 1e-15, "same dt");

  /* step(): one dt. */
  double t = -1;
  int64_t steps = -1;
  CHECK(spd_world_step(a) == SPD_OK, "step");
  spd_world_time(a, &t, &steps);
  CHECK(steps == 1 && fabs(t - dt) < 1e-12, "t = %g after one step (dt %g)", t, dt);

  /* advance(): whole steps, the rest carried over. */
  int32_t n = -1;
  double alpha = -1;
  CHECK(spd_world_advance(a, 2.5 * dt, &n, &alpha) == SPD_OK, "advance");
  CHECK(n == 2 && fabs(alpha - 0.5) < 1e-6, "2.5 dt -> %d steps, alpha %g", n, alpha);
  CHECK(spd_world_advance(a, 0.5 * dt, &n, &alpha) == SPD_OK && n == 1 && alpha < 1e-6,
        "0.5 dt more -> %d step (carry), alpha %g", n, alpha);
  CHECK(spd_world_advance(a, 0.0, &n, &alpha) == SPD_OK && n == 0, "0 -> %d", n);
  for (int i = 0; i < 10; ++i) spd_world_advance(a, 0.3 * dt, &n, NULL); /* 3 dt in ten frames */
  spd_world_time(a, &t, &steps);
  CHECK(steps == 1 + 3 + 3, "steps = %lld after 7 dt of frame time", (long long)steps);
  CHECK(spd_world_advance(a, -1.0, &n, NULL) == SPD_ERR_INVALID_ARGUMENT, "negative frame time");
  CHECK(spd_world_advance(a, NAN, &n, NULL) == SPD_ERR_INVALID_ARGUMENT, "NaN frame time");
  /* Clamp: a 1 s hitch on B becomes 3.5 dt: 3 steps and a warning. */
  CHECK(spd_world_advance(b, 1.0, &n, &alpha) == SPD_OK && n == 3 && fabs(alpha - 0.5) < 1e-6,
        "clamped advance: %d steps, alpha %g", n, alpha);
  CHECK(log.warnings == 1, "clamp warned (%d warnings)", log.warnings);

  /* Two worlds are independent. */
  double tb = 0;
  int64_t sb = 0;
  spd_world_time(b, &tb, &sb);
  CHECK(sb == 3, "B took its own 3 steps (%lld)", (long long)sb);
  char g[128];
  spd_world_get_param(b, "physics.gravity", g, sizeof g, NULL);
  CHECK(!strcmp(g, "[0.0, -3.0, 0.0]"), "B's gravity %s", g);
  spd_world_get_param(a, "physics.gravity", g, sizeof g, NULL);
  CHECK(!strcmp(g, "[0.0, -9.81, 0.0]"), "A's gravity %s", g);

  /* Particles. */
  int64_t count = 0;
  CHECK(spd_world_particle_count(a, &count) == SPD_OK && count == 125, "count %lld", (long long)count);
  float pos[3 * 125], vel[3 * 125];
  int8_t lvl[125];
  int64_t ids[125], got = 0;
  s = spd_world_read_particles(a, pos, vel, lvl, ids, 10, &got);
  CHECK(s == SPD_ERR_BUFFER_TOO_SMALL && got == 125, "small buffer: %s, count %lld", spd_status_name(s),
        (long long)got);
  s = spd_world_read_particles(a, pos, vel, lvl, ids, 125, &got);
  CHECK(s == SPD_OK && got == 125, "read %lld", (long long)got);
  int seen[125] = {0}, ok_ids = 1, inside = 1, fell = 0;
  for (int i = 0; i < 125; ++i) {
    if (ids[i] < 0 || ids[i] >= 125 || seen[ids[i]]++) ok_ids = 0;
    for (int k = 0; k < 3; ++k)
      if (!(pos[3 * i + k] > -0.05f && pos[3 * i + k] < 0.35f)) inside = 0;
    if (vel[3 * i + 1] < 0) ++fell;
    CHECK(lvl[i] == 0, "single scale: level %d", lvl[i]);
  }
  CHECK(ok_ids, "ids are 0..124, each once");
  CHECK(inside, "positions inside the tank");
  CHECK(fell > 60, "gravity pulls most particles down after 7 steps (%d)", fell);

  /* Device pointers (CPU: host memory) agree with the readout, in the same order. */
  spd_device_pointers d;
  CHECK(spd_world_device_pointers(a, &d) == SPD_OK, "device pointers");
  CHECK(d.backend == g_backend && d.count && d.position && d.capacity >= 125, "device pointers of the backend");
  if (g_backend == SPD_BACKEND_CPU) { /* host memory: compare directly (CUDA: device memory) */
    CHECK(*d.count == 125, "dp count");
    CHECK(!memcmp(d.position, pos, sizeof pos) && !memcmp(d.id, ids, sizeof ids), "dp == readout");
  }

  /* Parameters. */
  CHECK(spd_world_set_param(a, "physics.viscosity", "0.02") == SPD_OK, "set viscosity: %s", spd_last_error());
  CHECK(fabs(get_double(a, "physics.viscosity") - 0.02) < 1e-15, "viscosity round trip");
  CHECK(spd_world_set_param(a, "physics.gravity", "[0, -5, 0]") == SPD_OK, "set gravity: %s", spd_last_error());
  spd_world_get_param(a, "physics.gravity", g, sizeof g, NULL);
  CHECK(!strcmp(g, "[0.0, -5.0, 0.0]"), "gravity round trip: %s", g);
  s = spd_world_set_param(a, "physics.viscosity", "-1.0");
  CHECK(s == SPD_ERR_CONFIG && CONTAINS(spd_last_error(), "physics.viscosity"), "bad value: %s", spd_last_error());
  CHECK(fabs(get_double(a, "physics.viscosity") - 0.02) < 1e-15, "a rejected value changes nothing");
  s = spd_world_set_param(a, "physics.viscosty", "0.1");
  CHECK(s == SPD_ERR_CONFIG && CONTAINS(spd_last_error(), "did you mean 'physics.viscosity'"), "bad key: %s",
        spd_last_error());
  s = spd_world_set_param(a, "resolution.spacing", "0.01");
  CHECK(s == SPD_ERR_UNSUPPORTED && CONTAINS(spd_last_error(), "new world"), "not live: %s", spd_last_error());
  s = spd_world_set_param(a, "physics.gravity", "[5, 0, 0]");
  CHECK(s == SPD_ERR_CONFIG && CONTAINS(spd_last_error(), "vertical axis"), "up axis: %s", spd_last_error());
  s = spd_world_set_param(a, "physics.gravity", "\"down\"");
  CHECK(s == SPD_ERR_CONFIG && CONTAINS(spd_last_error(), "physics.gravity"), "type: %s", spd_last_error());
  char tiny[4];
  size_t need = 0;
  s = spd_world_get_param(a, "time.dt", tiny, sizeof tiny, &need);
  CHECK(s == SPD_ERR_BUFFER_TOO_SMALL && need > sizeof tiny, "get into a tiny buffer: %s need %zu",
        spd_status_name(s), need);
  /* A size query (buf NULL, size 0) is not an error: nothing logged, the last error kept. */
  size_t asked = 0;
  const int errors_before = log.errors;
  char last_before[256];
  snprintf(last_before, sizeof last_before, "%s", spd_last_error());
  s = spd_world_get_param(a, "time.dt", NULL, 0, &asked);
  CHECK(s == SPD_OK && asked == need, "size query: %s, %zu against %zu", spd_status_name(s), asked, need);
  CHECK(log.errors == errors_before && !strcmp(spd_last_error(), last_before), "a size query logged an error: %s",
        spd_last_error());
  CHECK(spd_world_get_param(a, "time.dt", NULL, 0, NULL) == SPD_ERR_INVALID_ARGUMENT, "size query without needed");
  s = spd_world_get_param(a, "scene.name", g, sizeof g, NULL);
  CHECK(s == SPD_OK && !strcmp(g, "\"api_box\""), "name %s", g);
  s = spd_world_get_param(a, "fluid[0].max", g, sizeof g, NULL);
  CHECK(s == SPD_OK && !strcmp(g, "[0.1, 0.1, 0.1]"), "array element path: %s", g);
  s = spd_world_get_param(a, "physics.nothing", g, sizeof g, NULL);
  CHECK(s == SPD_ERR_NOT_FOUND, "unknown get: %s", spd_status_name(s));
  CHECK(spd_world_step(a) == SPD_OK, "steps after set_param");

  /* Camera. */
  spd_camera c, c2;
  CHECK(spd_world_get_camera(a, &c) == SPD_OK && fabs(c.eye[0] - 2.0) < 1e-12, "scene default camera");
  c.eye[0] = 1.0;
  c.eye[1] = 0.5;
  c.eye[2] = 0.7;
  c.width = 640;
  CHECK(spd_world_set_camera(a, &c) == SPD_OK, "set camera: %s", spd_last_error());
  spd_world_get_camera(a, &c2);
  CHECK(c2.eye[0] == 1.0 && c2.eye[2] == 0.7 && c2.width == 640, "camera round trip");
  c2.target[0] = c2.eye[0];
  c2.target[1] = c2.eye[1];
  c2.target[2] = c2.eye[2];
  CHECK(spd_world_set_camera(a, &c2) == SPD_ERR_CONFIG && CONTAINS(spd_last_error(), "coincides"), "eye == target");
  CHECK(spd_world_clear_camera(a) == SPD_OK, "clear camera");
  spd_world_get_camera(a, &c2);
  CHECK(fabs(c2.eye[0] - 2.0) < 1e-12, "back to the scene camera");

  /* Stats. */
  spd_stats st;
  CHECK(spd_world_stats(a, &st) == SPD_OK && st.particles == 125 && st.level0 == 125 && st.dt == dt, "stats");

  /* Threads: two worlds stepped at the same time. */
  pthread_t ta, tbh;
  void *ra = NULL, *rb = NULL;
  int64_t sa0 = 0, sb0 = 0, sa1 = 0, sb1 = 0;
  spd_world_time(a, NULL, &sa0);
  spd_world_time(b, NULL, &sb0);
  pthread_create(&ta, NULL, step_many, a);
  pthread_create(&tbh, NULL, step_many, b);
  pthread_join(ta, &ra);
  pthread_join(tbh, &rb);
  spd_world_time(a, NULL, &sa1);
  spd_world_time(b, NULL, &sb1);
  CHECK(!ra && !rb && sa1 == sa0 + 20 && sb1 == sb0 + 20, "threads stepped both worlds");

  /* GL: get_proc that resolves nothing is reported, not called through. */
  CHECK(spd_world_gl_update(a) == SPD_ERR_INVALID_ARGUMENT, "gl_update without a buffer");
  spd_world_destroy(a);
  spd_world_destroy(b);
}

static void* no_gl(const char* name) {
  (void)name;
  return NULL;
}

static void test_backend_choice(void) {
  spd_create_options o;
  spd_create_options_init(&o);
  o.backend = (spd_backend)42;
  spd_world* w = NULL;
  CHECK(spd_world_create_from_string(kScene, "b", &o, &w) == SPD_ERR_INVALID_ARGUMENT &&
            CONTAINS(spd_last_error(), "backend"), "bad enum: %s", spd_last_error());
  o.backend = SPD_BACKEND_CUDA;
  spd_status s = spd_world_create_from_string(kScene, "b", &o, &w);
  if (s != SPD_OK) /* no GPU, or a CPU-only build: a device or unsupported error naming the option */
    CHECK((s == SPD_ERR_DEVICE || s == SPD_ERR_UNSUPPORTED) && CONTAINS(spd_last_error(), "SPD_BACKEND_CUDA"),
          "cuda without a GPU: %s %s", spd_status_name(s), spd_last_error());
  spd_world_destroy(w);
}

static void test_gl_unresolved(void) {
  spd_world* w = create(kScene, NULL);
  if (!w) return;
  spd_status s = spd_world_gl_register_buffer(w, no_gl, 7);
  CHECK(s == SPD_ERR_UNSUPPORTED && CONTAINS(spd_last_error(), "glBindBuffer"), "no GL: %s", spd_last_error());
  CHECK(spd_world_gl_register_buffer(w, NULL, 7) == SPD_ERR_INVALID_ARGUMENT, "NULL get_proc");
  spd_world_destroy(w);
}

/* The camera_lod example plugin, loaded by libspindrift from the scene and by name. */
static void test_plugin(void) {
  char text[4096];
  snprintf(text, sizeof text,
           "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [0.6, 0.3, 0.2]\n[resolution]\nspacing = 0.025\n"
           "[[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.6, 0.1, 0.2]\n[physics]\nsound_speed = 20.0\n"
           "[adaptivity]\nenabled = true\n[camera]\neye = [-0.2, 0.05, 0.1]\ntarget = [0.4, 0.05, 0.1]\n"
           "[strategies.split]\ntype = \"camera_lod\"\nsplit_distance = 0.4\n"
           "[plugins]\nload = [\"%s\"]\n", CAMERA_LOD_PLUGIN);
  spd_create_options opt;
  spd_create_options_init(&opt);
  opt.backend = g_backend;
  spd_world* w = create(text, &opt);
  if (!w) return;
  spd_world_step(w);
  spd_world_step(w);
  spd_stats st;
  CHECK(spd_world_stats(w, &st) == SPD_OK && st.level1 > 100 && st.splits > 10, "camera_lod split: %lld level-1",
        (long long)st.level1);
  /* Everything high-resolution is near the camera. */
  int64_t n = 0;
  spd_world_particle_count(w, &n);
  float* p = (float*)malloc(sizeof(float) * 3 * (size_t)n);
  int8_t* l = (int8_t*)malloc((size_t)n);
  spd_world_read_particles(w, p, NULL, l, NULL, n, &n);
  int far_hi = 0;
  for (int64_t i = 0; i < n; ++i) {
    double dx = p[3 * i] + 0.2, dy = p[3 * i + 1] - 0.05, dz = p[3 * i + 2] - 0.1;
    if (l[i] == 1 && sqrt(dx * dx + dy * dy + dz * dz) > 0.4 + 0.0125) ++far_hi;
  }
  CHECK(far_hi == 0, "%d level-1 particles beyond split_distance", far_hi);
  free(p);
  free(l);
  spd_world_destroy(w);
}

int main(int argc, char** argv) {
  if (argc > 1 && !strcmp(argv[1], "cuda")) {
    g_backend = SPD_BACKEND_CUDA;
    spd_create_options o;
    spd_create_options_init(&o);
    o.backend = SPD_BACKEND_CUDA;
    spd_world* w = NULL;
    if (spd_world_create_from_string(kScene, "probe", &o, &w) != SPD_OK) {
      printf("test_api cuda: skipped: %s\n", spd_last_error());
      return 77; /* SKIP_RETURN_CODE */
    }
    spd_world_destroy(w);
  }
  char path[] = "/tmp/spindrift_api_XXXXXX";
  int fd = mkstemp(path);
  if (fd < 0) return 100;
  char text[2048];
  snprintf(text, sizeof text, "%s[output]\nwrite_frames = false\n", kScene);
  /* B: same box, weaker gravity. */
  char* at = strstr(text, "[physics]\n");
  char b[2048];
  snprintf(b, sizeof b, "%.*s[physics]\ngravity = [0.0, -3.0, 0.0]\n%s", (int)(at - text), text,
           at + strlen("[physics]\n"));
  if (write(fd, b, strlen(b)) != (ssize_t)strlen(b)) return 101;
  close(fd);

  CHECK(spd_api_version() == SPD_API_VERSION, "api version");
  test_errors();
  test_world(path);
  test_backend_choice();
  test_gl_unresolved();
  test_plugin();
  unlink(path);
  printf("test_api: %d checks, %d failed\n", g_checks, g_failures);
  return g_failures ? 1 : 0;
}
