// Checkpoints and failure dumps (issue 9), host side (HDF5 stays in checkpoint.cpp).
//
// OUT/checkpoints/checkpoint_NNNNNN.h5 (NNNNNN = the output frame after which it was
// taken) holds a WorldState bit for bit plus what the run loop needs to continue: the
// frame, the end time, the resolved scene text. Written as NAME.tmp, flushed, fsync'ed
// and renamed, so a checkpoint on disk is always complete.
//
// OUT/failure.h5 is written when a guard trips: the offending particle, its
// neighbourhood and the message.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/io/output.h"
#include "core/sim/world_state.h"

namespace sph {

struct CheckpointMeta {
  int64_t frame = 0;          // last output frame written before the checkpoint
  double end_time = 0.0;      // the run's end time (scene time.end or --end)
  std::string scene_toml;     // the resolved scene (scene.resolved.toml)
  std::string backend;        // backend that wrote it ("cpu" or "cuda")
  int64_t prev_splits = 0, prev_merges = 0;  // cumulative counts at the last frame (stats.csv)
};

std::string checkpoint_dir(const std::string& out_dir);
std::string checkpoint_path(const std::string& out_dir, int64_t frame);

// Writes atomically; throws std::runtime_error naming the file on failure.
void write_checkpoint(const std::string& path, const CheckpointMeta& meta, const WorldState& state);
// Throws ConfigError naming the file when it cannot be read or is not a checkpoint.
void read_checkpoint(const std::string& path, CheckpointMeta& meta, WorldState& state);
void read_checkpoint_meta(const std::string& path, CheckpointMeta& meta);  // attributes only

// Complete checkpoints in out_dir, oldest first (temporary files are ignored).
std::vector<std::string> list_checkpoints(const std::string& out_dir);
// Deletes all but the newest `keep` checkpoints.
void prune_checkpoints(const std::string& out_dir, int64_t keep);

// failure.h5: root attributes message, time, step, quantity, value, offender id, level,
// index and position; group /offender (the particle), group /neighbourhood with the
// particles within radius of the offender (or, when its position is not finite, the
// `fallback` particles next to it in array order, which is cell order), in the frame layout.
struct FailureDump {
  std::string message, quantity;
  double value = 0.0, time = 0.0, radius = 0.0;
  int64_t step = 0;
  GuardTrip trip;
  FrameSnapshot neighbourhood;
};
// Selects the neighbourhood of the offender from a snapshot of all particles.
FrameSnapshot select_neighbourhood(const FrameSnapshot& all, const GuardTrip& trip, double radius,
                                   size_t fallback = 64);
void write_failure(const std::string& path, const FailureDump& d);

}  // namespace sph
