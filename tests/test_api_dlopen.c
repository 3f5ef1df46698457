/* libspindrift loaded the way game engines load native libraries: dlopen(RTLD_LOCAL),
 * functions by dlsym. A plugin loaded from such a library must still resolve the
 * engine's symbols (the loader promotes libspindrift to the global scope first), so a
 * scene using the camera_lod plugin must build and split. Exit status 0 on success. */
#include <dlfcn.h>
#include <stdio.h>
#include <string.h>

#include "spindrift.h"

typedef spd_status (*create_fn)(const char*, const char*, const spd_create_options*, spd_world**);
typedef spd_status (*step_fn)(spd_world*);
typedef spd_status (*stats_fn)(spd_world*, spd_stats*);
typedef void (*destroy_fn)(spd_world*);
typedef const char* (*error_fn)(void);
typedef void (*init_fn)(spd_create_options*);

int main(void) {
  void* lib = dlopen(SPINDRIFT_LIB, RTLD_NOW | RTLD_LOCAL);
  if (!lib) {
    fprintf(stderr, "dlopen %s: %s\n", SPINDRIFT_LIB, dlerror());
    return 1;
  }
  create_fn create = (create_fn)dlsym(lib, "spd_world_create_from_string");
  step_fn step = (step_fn)dlsym(lib, "spd_world_step");
  stats_fn stats = (stats_fn)dlsym(lib, "spd_world_stats");
  destroy_fn destroy = (destroy_fn)dlsym(lib, "spd_world_destroy");
  error_fn last_error = (error_fn)dlsym(lib, "spd_last_error");
  init_fn init = (init_fn)dlsym(lib, "spd_create_options_init");
  if (!create || !step || !stats || !destroy || !last_error || !init) {
    fprintf(stderr, "missing C API symbols\n");
    return 1;
  }
  char scene[2048];
  snprintf(scene, sizeof scene,
           "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [0.6, 0.3, 0.2]\n[resolution]\nspacing = 0.025\n"
           "[[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.6, 0.1, 0.2]\n[physics]\nsound_speed = 20.0\n"
           "[adaptivity]\nenabled = true\n[camera]\neye = [-0.2, 0.05, 0.1]\ntarget = [0.4, 0.05, 0.1]\n"
           "[strategies.split]\ntype = \"camera_lod\"\nsplit_distance = 0.4\n[plugins]\nload = [\"%s\"]\n",
           CAMERA_LOD_PLUGIN);
  spd_create_options o;
  init(&o);
  o.backend = SPD_BACKEND_CPU;
  spd_world* w = NULL;
  spd_status s = create(scene, "dlopen", &o, &w);
  if (s != SPD_OK) {
    fprintf(stderr, "create: %s\n", last_error());
    return 1;
  }
  step(w);
  step(w);
  spd_stats st;
  stats(w, &st);
  printf("test_api_dlopen: %lld particles, %lld level 1, %lld splits\n", (long long)st.particles,
         (long long)st.level1, (long long)st.splits);
  destroy(w);
  return st.splits > 10 && st.level1 > 80 ? 0 : 1;
}
