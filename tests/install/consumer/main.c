/* Out-of-tree consumer: creates a world through the installed libspindrift with its own
 * plugin (slab, from argv[1]) and the installed camera_lod, steps it, checks results. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <spindrift.h>

static int check(spd_status s, const char* what) {
  if (s != SPD_OK) {
    fprintf(stderr, "consumer: %s: %s: %s\n", what, spd_status_name(s), spd_last_error());
    exit(1);
  }
  return 0;
}

int main(int argc, char** argv) {
  if (argc < 2) return 2;
  const char* scene =
      "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [0.3, 0.3, 0.3]\n[resolution]\nspacing = 0.02\n"
      "[[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.1, 0.1, 0.1]\n[physics]\nsound_speed = 10.0\n"
      "[adaptivity]\nenabled = true\ncapacity_factor = 8.0\n[strategies.split]\ntype = \"slab\"\ny_max = 0.04\n"
      "[plugins]\nload = [\"slab\", \"camera_lod\"]\n";
  const char* paths[2] = {argv[1], INSTALLED_PLUGIN_DIR};
  spd_create_options o;
  spd_create_options_init(&o);
  o.backend = SPD_BACKEND_CPU;
  o.plugin_paths = paths;
  o.num_plugin_paths = 2;
  spd_world* w = NULL;
  check(spd_world_create_from_string(scene, "consumer", &o, &w), "create");
  for (int i = 0; i < 3; ++i) check(spd_world_step(w), "step");
  spd_stats st;
  check(spd_world_stats(w, &st), "stats");
  printf("consumer: %lld particles, %lld level 1, %lld splits\n", (long long)st.particles, (long long)st.level1,
         (long long)st.splits);
  /* 125 particles on a 0.02 lattice from 0.01: the two bottom layers (y = 0.01, 0.03) split. */
  if (st.splits != 50 || st.level1 != 400) {
    fprintf(stderr, "consumer: expected 50 splits and 400 level-1 particles\n");
    return 1;
  }
  spd_world_destroy(w);
  char cmd[4096];
  snprintf(cmd, sizeof cmd, "%s/consumer_cpp", argv[1]);
  return system(cmd) == 0 ? 0 : 1;
}
