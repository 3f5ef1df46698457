// Output of a run (host side, no CUDA): one HDF5 file per frame, an XDMF index that
// ParaView opens as a time series, static boundary particles, probes.csv and stats.csv.
// Every file is written to a temporary name, flushed and renamed, so a run killed at
// any moment leaves only complete files behind.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace sph {

// Host copy of the fluid particles at one output time.
struct FrameSnapshot {
  double time = 0.0;
  int64_t step = 0;
  int64_t frame = 0;
  std::vector<float> position;  // 3N, xyz interleaved (m)
  std::vector<float> velocity;  // 3N (m/s)
  std::vector<float> density;   // N (kg/m^3)
  std::vector<float> pressure;  // N (Pa)
  std::vector<float> mass;      // N (kg)
  std::vector<float> h;         // N support radius (m)
  std::vector<float> blend;     // N blending coefficient Lambda (empty: not written)
  std::vector<int8_t> level;    // N (0 = base scale, 1 = high resolution)
  std::vector<int8_t> state;    // N (0 default, 1 insert, 2 delete; empty: not written)
  std::vector<int64_t> id;      // N stable ids
  std::vector<int32_t> neighbors;  // N neighbour counts (not written; used by probes)
  size_t count() const { return id.size(); }
};

struct StaticSnapshot {
  std::vector<float> position;  // 3M boundary particle positions
  std::vector<float> volume;    // M boundary volumes psi (m^3)
  std::vector<int32_t> object;  // M: 0 = tank, k = obstacle k (1-based)
  std::vector<std::string> object_names;  // "tank", then obstacle names
};

class OutputWriter {
 public:
  // Creates out_dir (and out_dir/frames), writes scene.resolved.toml.
  // Throws std::runtime_error naming the path when a directory or file cannot be written.
  OutputWriter(const std::string& out_dir, const std::string& resolved_scene_toml);

  OutputWriter(const OutputWriter&) = delete;  // owns the CSV FILE* handles
  OutputWriter& operator=(const OutputWriter&) = delete;

  const std::string& dir() const { return m_dir; }

  // static.h5: group /boundary with position [M,3] float32, volume, object (int32), and an
  // attribute listing object names.
  void write_static(const StaticSnapshot& s);

  // frames/NNNNNN.h5 (NNNNNN = frame, zero padded to 6): root attributes time (double),
  // step (int64), frame (int64), units = "SI"; group /fluid with position [N,3] float32,
  // velocity [N,3] float32, density, pressure, mass, h (float32 [N]), level (int8),
  // id (int64), connectivity (int32 [N], 0..N-1, for XDMF Polyvertex), plus state (int8)
  // and blend (float32) when present. Then fluid.xdmf is rewritten atomically listing
  // every frame written so far (Temporal collection, Polyvertex topology).
  void write_frame(const FrameSnapshot& f);

  // CSV files with a header row; a value is written with enough digits to round-trip.
  void set_probe_columns(const std::vector<std::string>& names);  // writes "time,<names>"
  void append_probes(double time, const std::vector<double>& values);
  void set_stats_columns(const std::vector<std::string>& names);  // full header
  void append_stats(const std::vector<double>& values);

  // Flush CSV streams (also done after every append: a killed run loses no row).
  void flush();

  // Continue an earlier run in this directory after a checkpoint taken at output frame
  // last_frame (issue 9): frame files above last_frame are deleted, fluid.xdmf lists
  // the frames 0..last_frame found on disk, probes.csv and stats.csv keep their header
  // and their first `rows` data rows (rewritten atomically) and are then appended to.
  // Call instead of set_probe_columns/set_stats_columns.
  void resume(int64_t last_frame, size_t rows, const std::vector<std::string>& probe_cols,
              const std::vector<std::string>& stats_cols);

  ~OutputWriter();

 private:
  void write_xdmf();
  std::string m_dir;
  struct FrameEntry {
    int64_t frame;
    double time;
    size_t count;
    bool has_state;
    bool has_blend;
  };
  std::vector<FrameEntry> m_frames;
  std::vector<std::string> m_probe_cols, m_stats_cols;
  void* m_probes = nullptr;  // FILE*
  void* m_stats = nullptr;   // FILE*
};

// Where OutputWriter::write_frame puts frame `frame`, relative to the output directory.
std::string frame_rel_path(int64_t frame);

// Read a frame back (tests and tools).
FrameSnapshot read_frame(const std::string& path);

// Read static.h5 back (tests and tools); object_names split at the commas.
StaticSnapshot read_static(const std::string& path);

}  // namespace sph
