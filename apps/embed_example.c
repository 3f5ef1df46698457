/* embed_example: drives a Spindrift world the way a game does, through the C API only.
 *
 *   embed_example [--scene FILE.toml] [--frames N] [--fps HZ] [--plugin FILE.so]
 *                 [--backend cpu|cuda|auto]
 *
 * Fixed frame rate (the game's frame time goes into spd_world_advance, which takes
 * whole fixed steps and carries the rest), a camera orbiting the tank, and every frame
 * a readout of the particles (count per level, x of the centre of mass, nearest particle to the
 * camera) printed with the frame's statistics. Without --scene it builds a small dam
 * break from a string; with --plugin pointing at libspindrift_camera_lod.so (and no
 * --scene) the dam break runs on two scales and the resolution follows the camera.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "spindrift.h"

static const char* kDefaultScene =
    "[scene]\nname = \"embed_dam_break\"\n"
    "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [1.2, 0.6, 0.4]\n"
    "[resolution]\ntarget_count = 4000\n"
    "[[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.4, 0.4, 0.4]\n"
    "[physics]\nviscosity = 0.005\nartificial_viscosity = 0.02\n"
    "[time]\nend = 10.0\n";

/* With --plugin and no --scene: the same tank on two scales, refined near the camera by
 * the camera_lod example plugin (plugins/examples/camera_lod). */
static const char* kLodScene =
    "[scene]\nname = \"embed_camera_lod\"\n"
    "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [1.2, 0.6, 0.4]\n"
    "[resolution]\ntarget_count = 4000\n"
    "[[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.4, 0.4, 0.4]\n"
    "[physics]\nviscosity = 0.005\nartificial_viscosity = 0.02\n"
    "[adaptivity]\nenabled = true\nhysteresis_steps = 10\n"
    "[strategies.split]\ntype = \"camera_lod\"\nsplit_distance = 1.2\nmerge_distance = 1.5\n"
    "[time]\nend = 10.0\n";

static void log_to_stderr(void* user, spd_log_level level, const char* msg) {
  static const char* names[] = {"debug", "info", "warning", "error"};
  (void)user;
  fprintf(stderr, "[spindrift %s] %s\n", names[level >= 0 && level <= 3 ? level : 3], msg);
}

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int fail(const char* what, spd_status s) {
  fprintf(stderr, "embed_example: %s failed: %s: %s\n", what, spd_status_name(s), spd_last_error());
  return s == SPD_ERR_CONFIG ? 2 : 3;
}

int main(int argc, char** argv) {
  const char* scene = NULL;
  const char* plugin = NULL;
  int frames = 90;
  double fps = 60.0;
  spd_create_options opt;
  spd_create_options_init(&opt);
  opt.log = log_to_stderr;
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--scene") && i + 1 < argc) scene = argv[++i];
    else if (!strcmp(argv[i], "--frames") && i + 1 < argc) frames = atoi(argv[++i]);
    else if (!strcmp(argv[i], "--fps") && i + 1 < argc) fps = atof(argv[++i]);
    else if (!strcmp(argv[i], "--plugin") && i + 1 < argc) plugin = argv[++i];
    else if (!strcmp(argv[i], "--backend") && i + 1 < argc) {
      const char* b = argv[++i];
      opt.backend = !strcmp(b, "cpu") ? SPD_BACKEND_CPU : !strcmp(b, "cuda") ? SPD_BACKEND_CUDA : SPD_BACKEND_AUTO;
    } else {
      fprintf(stderr,
              "usage: %s [--scene FILE.toml] [--frames N] [--fps HZ] [--plugin FILE.so] "
              "[--backend cpu|cuda|auto]\n", argv[0]);
      return 2;
    }
  }
  if (frames < 1 || !(fps > 0)) {
    fprintf(stderr, "embed_example: --frames must be >= 1 and --fps > 0\n");
    return 2;
  }
  if (plugin) {
    opt.plugin_paths = &plugin;
    opt.num_plugin_paths = 1;
  }

  spd_world* w = NULL;
  spd_status s = scene ? spd_world_create_from_file(scene, &opt, &w)
                       : spd_world_create_from_string(plugin ? kLodScene : kDefaultScene, "embed_example", &opt, &w);
  if (s != SPD_OK) return fail("creating the world", s);

  char dt[64];
  size_t need = 0;
  s = spd_world_get_param(w, "time.dt", dt, sizeof dt, &need);
  if (s != SPD_OK) return fail("reading time.dt", s);
  printf("spindrift %s (C API %d): dt = %s s, %d frames at %.0f Hz\n", spd_version_string(), spd_api_version(), dt,
         frames, fps);

  int64_t cap = 0;
  float* pos = NULL;
  int8_t* lvl = NULL;
  spd_camera cam;
  spd_world_get_camera(w, &cam);
  const double cx = 0.6, cy = 0.2, cz = 0.2, radius = 1.6;
  printf("frame   t(s)  steps  particles  level0  level1  splits  merges  centre_x  nearest(m)  ms/frame\n");
  double total_ms = 0;
  for (int f = 0; f < frames; ++f) {
    /* The game moves its camera; the engine's camera-dependent strategies follow. */
    double a = 2.0 * 3.14159265358979 * f / (double)frames;
    cam.eye[0] = cx + radius * cos(a);
    cam.eye[1] = 0.8;
    cam.eye[2] = cz + radius * sin(a);
    cam.target[0] = cx;
    cam.target[1] = cy;
    cam.target[2] = cz;
    if ((s = spd_world_set_camera(w, &cam)) != SPD_OK) return fail("setting the camera", s);

    double t0 = now_s();
    int32_t steps = 0;
    if ((s = spd_world_advance(w, 1.0 / fps, &steps, NULL)) != SPD_OK) return fail("advancing", s);

    int64_t n = 0;
    if ((s = spd_world_particle_count(w, &n)) != SPD_OK) return fail("counting particles", s);
    if (n > cap) {
      cap = n + n / 2;
      pos = (float*)realloc(pos, sizeof(float) * 3 * (size_t)cap);
      lvl = (int8_t*)realloc(lvl, (size_t)cap);
      if (!pos || !lvl) {
        fprintf(stderr, "embed_example: out of memory\n");
        return 3;
      }
    }
    if ((s = spd_world_read_particles(w, pos, NULL, lvl, NULL, cap, &n)) != SPD_OK) return fail("reading", s);
    double ms = 1e3 * (now_s() - t0);
    total_ms += ms;

    double sx = 0, nearest = 1e30;
    for (int64_t i = 0; i < n; ++i) {
      double dx = pos[3 * i] - cam.eye[0], dy = pos[3 * i + 1] - cam.eye[1], dz = pos[3 * i + 2] - cam.eye[2];
      double d = sqrt(dx * dx + dy * dy + dz * dz);
      if (d < nearest) nearest = d;
      sx += pos[3 * i];
    }
    spd_stats st;
    if ((s = spd_world_stats(w, &st)) != SPD_OK) return fail("reading stats", s);
    printf("%5d %6.3f %6d %10lld %7lld %7lld %7lld %7lld %9.4f %11.4f %9.2f\n", f, st.time, steps,
           (long long)st.particles, (long long)st.level0, (long long)st.level1, (long long)st.splits,
           (long long)st.merges, n ? sx / (double)n : 0.0, nearest, ms);
  }
  printf("average %.2f ms per frame (%d frames)\n", total_ms / frames, frames);
  free(pos);
  free(lvl);
  spd_world_destroy(w);
  return 0;
}
