// Checkpoint and failure-dump files (see checkpoint.h for the layout).
#include "core/sim/checkpoint.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <utility>

#include "core/base/error.h"

namespace sph {
namespace {

namespace fs = std::filesystem;
constexpr int kFormatVersion = 1;

[[noreturn]] void fail(const std::string& msg) { throw std::runtime_error(msg); }

// Automatic HDF5 error printing off while our calls run.
struct H5Quiet {
  H5E_auto2_t func = nullptr;
  void* data = nullptr;
  H5Quiet() {
    H5Eget_auto2(H5E_DEFAULT, &func, &data);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~H5Quiet() { H5Eset_auto2(H5E_DEFAULT, func, data); }
};

struct Id {
  hid_t id = H5I_INVALID_HID;
  herr_t (*close_fn)(hid_t) = nullptr;
  Id(hid_t i, herr_t (*c)(hid_t)) : id(i), close_fn(c) {}
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  ~Id() { close(); }
  herr_t close() {
    herr_t r = 0;
    if (id >= 0 && close_fn) r = close_fn(id);
    id = H5I_INVALID_HID;
    return r;
  }
};

hid_t must(hid_t id, const std::string& what) {
  if (id < 0) fail("HDF5: cannot " + what);
  return id;
}
void must(herr_t r, const std::string& what, int) {
  if (r < 0) fail("HDF5: cannot " + what);
}

template <class T>
hid_t h5type();
template <> hid_t h5type<double>() { return H5T_NATIVE_DOUBLE; }
template <> hid_t h5type<int64_t>() { return H5T_NATIVE_INT64; }
template <> hid_t h5type<int32_t>() { return H5T_NATIVE_INT32; }
template <> hid_t h5type<float>() { return H5T_NATIVE_FLOAT; }
template <> hid_t h5type<int8_t>() { return H5T_NATIVE_INT8; }
template <> hid_t h5type<uint8_t>() { return H5T_NATIVE_UINT8; }

template <class T>
void attr(hid_t loc, const char* name, T v, const std::string& file) {
  Id sp(must(H5Screate(H5S_SCALAR), "create dataspace"), H5Sclose);
  Id a(must(H5Acreate2(loc, name, h5type<T>(), sp.id, H5P_DEFAULT, H5P_DEFAULT),
            fmt::format("create attribute '{}' in '{}'", name, file)),
       H5Aclose);
  must(H5Awrite(a.id, h5type<T>(), &v), fmt::format("write attribute '{}' in '{}'", name, file), 0);
}

void str_attr(hid_t loc, const char* name, const std::string& v, const std::string& file) {
  Id t(must(H5Tcopy(H5T_C_S1), "copy string type"), H5Tclose);
  H5Tset_size(t.id, H5T_VARIABLE);
  H5Tset_cset(t.id, H5T_CSET_UTF8);
  Id sp(must(H5Screate(H5S_SCALAR), "create dataspace"), H5Sclose);
  Id a(must(H5Acreate2(loc, name, t.id, sp.id, H5P_DEFAULT, H5P_DEFAULT),
            fmt::format("create attribute '{}' in '{}'", name, file)),
       H5Aclose);
  const char* p = v.c_str();
  must(H5Awrite(a.id, t.id, &p), fmt::format("write attribute '{}' in '{}'", name, file), 0);
}

template <class T>
T read_attr(hid_t loc, const char* name, const std::string& file) {
  if (H5Aexists(loc, name) <= 0) throw ConfigError(fmt::format("'{}': attribute '{}' is missing", file, name));
  Id a(must(H5Aopen(loc, name, H5P_DEFAULT), fmt::format("open attribute '{}' in '{}'", name, file)), H5Aclose);
  T v{};
  must(H5Aread(a.id, h5type<T>(), &v), fmt::format("read attribute '{}' in '{}'", name, file), 0);
  return v;
}

std::string read_str_attr(hid_t loc, const char* name, const std::string& file) {
  if (H5Aexists(loc, name) <= 0) throw ConfigError(fmt::format("'{}': attribute '{}' is missing", file, name));
  Id a(must(H5Aopen(loc, name, H5P_DEFAULT), fmt::format("open attribute '{}' in '{}'", name, file)), H5Aclose);
  Id t(must(H5Tcopy(H5T_C_S1), "copy string type"), H5Tclose);
  H5Tset_size(t.id, H5T_VARIABLE);
  H5Tset_cset(t.id, H5T_CSET_UTF8);
  char* p = nullptr;
  must(H5Aread(a.id, t.id, &p), fmt::format("read attribute '{}' in '{}'", name, file), 0);
  std::string s = p ? p : "";
  if (p) H5free_memory(p);
  return s;
}

template <class T>
void dataset(hid_t loc, const std::string& name, const T* data, size_t rows, size_t cols, const std::string& file) {
  hsize_t dims[2] = {hsize_t(rows), hsize_t(cols)};
  Id sp(must(H5Screate_simple(cols == 1 ? 1 : 2, dims, nullptr), "create dataspace"), H5Sclose);
  Id d(must(H5Dcreate2(loc, name.c_str(), h5type<T>(), sp.id, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
            fmt::format("create dataset '{}' in '{}'", name, file)),
       H5Dclose);
  if (rows * cols != 0)
    must(H5Dwrite(d.id, h5type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data),
         fmt::format("write dataset '{}' in '{}'", name, file), 0);
}

std::vector<uint8_t> read_bytes(hid_t loc, const std::string& name, const std::string& file) {
  Id d(must(H5Dopen2(loc, name.c_str(), H5P_DEFAULT), fmt::format("open dataset '{}' in '{}'", name, file)),
       H5Dclose);
  Id sp(must(H5Dget_space(d.id), "get dataspace"), H5Sclose);
  hssize_t n = H5Sget_simple_extent_npoints(sp.id);
  if (n < 0) fail(fmt::format("HDF5: cannot size dataset '{}' in '{}'", name, file));
  std::vector<uint8_t> v(static_cast<size_t>(n));
  if (n)
    must(H5Dread(d.id, H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()),
         fmt::format("read dataset '{}' in '{}'", name, file), 0);
  return v;
}

void fsync_fd_path(const std::string& path, int flags) {
  int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd < 0) fail(fmt::format("cannot open '{}' for fsync: {}", path, std::strerror(errno)));
  int r = ::fsync(fd);
  int err = errno;
  ::close(fd);
  if (r != 0) fail(fmt::format("cannot fsync '{}': {}", path, std::strerror(err)));
}

// Creates path.tmp, fill() writes into it, then flush, close, fsync, rename, fsync dir.
template <class Fill>
void write_atomic(const std::string& path, Fill&& fill) {
  H5Quiet quiet;
  const std::string tmp = path + ".tmp";
  try {
    {
      Id fapl(must(H5Pcreate(H5P_FILE_ACCESS), "create file access list"), H5Pclose);
      H5Pset_fclose_degree(fapl.id, H5F_CLOSE_STRONG);
      errno = 0;
      hid_t fid = H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.id);
      if (fid < 0) fail(fmt::format("cannot create '{}': {}", tmp, errno ? std::strerror(errno) : "HDF5 error"));
      Id f(fid, H5Fclose);
      fill(f.id, tmp);
      must(H5Fflush(f.id, H5F_SCOPE_LOCAL), fmt::format("flush '{}'", tmp), 0);
      must(f.close(), fmt::format("close '{}'", tmp), 0);
    }
    fsync_fd_path(tmp, O_RDONLY);
    if (std::rename(tmp.c_str(), path.c_str()) != 0)
      fail(fmt::format("cannot rename '{}' to '{}': {}", tmp, path, std::strerror(errno)));
    std::string dir = fs::path(path).parent_path().string();
    fsync_fd_path(dir.empty() ? "." : dir, O_RDONLY | O_DIRECTORY);
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
}

void write_arrays(hid_t file, const char* group, const std::vector<StateArray>& arrays, const std::string& path) {
  Id g(must(H5Gcreate2(file, group, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
            fmt::format("create group '{}' in '{}'", group, path)),
       H5Gclose);
  attr<int64_t>(g.id, "count", int64_t(arrays.size()), path);
  for (size_t k = 0; k < arrays.size(); ++k) {
    const StateArray& a = arrays[k];
    // Numbered names keep the registration order; the field name is an attribute.
    const std::string ds = fmt::format("{:03d}", k);
    dataset<uint8_t>(g.id, ds, a.bytes.data(), a.bytes.size(), 1, path);
    Id d(must(H5Dopen2(g.id, ds.c_str(), H5P_DEFAULT), "reopen dataset"), H5Dclose);
    str_attr(d.id, "name", a.name, path);
    attr<int32_t>(d.id, "type", a.type, path);
    attr<int32_t>(d.id, "elem_bytes", a.elem_bytes, path);
  }
}

std::vector<StateArray> read_arrays(hid_t file, const char* group, const std::string& path) {
  if (H5Lexists(file, group, H5P_DEFAULT) <= 0)
    throw ConfigError(fmt::format("'{}': group '/{}' is missing; not a Spindrift checkpoint", path, group));
  Id g(must(H5Gopen2(file, group, H5P_DEFAULT), fmt::format("open group '{}' in '{}'", group, path)), H5Gclose);
  const int64_t n = read_attr<int64_t>(g.id, "count", path);
  if (n < 0 || n > 4096) throw ConfigError(fmt::format("'{}': implausible array count {}", path, n));
  std::vector<StateArray> out;
  for (int64_t k = 0; k < n; ++k) {
    const std::string ds = fmt::format("{:03d}", k);
    StateArray a;
    a.bytes = read_bytes(g.id, ds, path);
    Id d(must(H5Dopen2(g.id, ds.c_str(), H5P_DEFAULT), "reopen dataset"), H5Dclose);
    a.name = read_str_attr(d.id, "name", path);
    a.type = read_attr<int32_t>(d.id, "type", path);
    a.elem_bytes = read_attr<int32_t>(d.id, "elem_bytes", path);
    if (a.elem_bytes <= 0 || a.bytes.size() % size_t(a.elem_bytes) != 0)
      throw ConfigError(fmt::format("'{}': array '{}' has {} bytes, not a multiple of {}", path, a.name,
                                    a.bytes.size(), a.elem_bytes));
    out.push_back(std::move(a));
  }
  return out;
}

bool parse_checkpoint_name(const std::string& name, int64_t& frame) {
  // checkpoint_NNNNNN.h5
  const std::string pre = "checkpoint_", suf = ".h5";
  if (name.size() <= pre.size() + suf.size() || name.compare(0, pre.size(), pre) != 0 ||
      name.compare(name.size() - suf.size(), suf.size(), suf) != 0)
    return false;
  const std::string digits = name.substr(pre.size(), name.size() - pre.size() - suf.size());
  if (digits.empty() || digits.size() > 12) return false;
  for (char c : digits)
    if (c < '0' || c > '9') return false;
  frame = std::stoll(digits);
  return true;
}

void snapshot_group(hid_t file, const char* group, const FrameSnapshot& f, const std::string& path) {
  Id g(must(H5Gcreate2(file, group, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
            fmt::format("create group '{}' in '{}'", group, path)),
       H5Gclose);
  const size_t n = f.count();
  dataset(g.id, "position", f.position.data(), n, 3, path);
  dataset(g.id, "velocity", f.velocity.data(), n, 3, path);
  dataset(g.id, "density", f.density.data(), n, 1, path);
  dataset(g.id, "pressure", f.pressure.data(), n, 1, path);
  dataset(g.id, "mass", f.mass.data(), n, 1, path);
  dataset(g.id, "h", f.h.data(), n, 1, path);
  dataset(g.id, "level", f.level.data(), n, 1, path);
  dataset(g.id, "id", f.id.data(), n, 1, path);
  if (f.state.size() == n) dataset(g.id, "state", f.state.data(), n, 1, path);
  if (f.blend.size() == n) dataset(g.id, "blend", f.blend.data(), n, 1, path);
}

void read_impl(const std::string& path, CheckpointMeta& meta, WorldState* st);

}  // namespace

std::string checkpoint_dir(const std::string& out_dir) { return out_dir + "/checkpoints"; }
std::string checkpoint_path(const std::string& out_dir, int64_t frame) {
  return fmt::format("{}/checkpoint_{:06d}.h5", checkpoint_dir(out_dir), frame);
}

void write_checkpoint(const std::string& path, const CheckpointMeta& meta, const WorldState& s) {
  std::error_code ec;
  fs::create_directories(fs::path(path).parent_path(), ec);
  if (ec) fail(fmt::format("cannot create directory '{}': {}", fs::path(path).parent_path().string(), ec.message()));
  write_atomic(path, [&](hid_t f, const std::string& p) {
    attr<int32_t>(f, "format_version", kFormatVersion, p);
    attr<int64_t>(f, "frame", meta.frame, p);
    attr<double>(f, "end_time", meta.end_time, p);
    attr<int64_t>(f, "prev_splits", meta.prev_splits, p);
    attr<int64_t>(f, "prev_merges", meta.prev_merges, p);
    str_attr(f, "scene_toml", meta.scene_toml, p);
    str_attr(f, "backend", meta.backend, p);
    attr<int64_t>(f, "steps", s.steps, p);
    attr<double>(f, "time", s.time, p);
    attr<int64_t>(f, "capacity", s.capacity, p);
    attr<int64_t>(f, "total", s.total, p);
    write_arrays(f, "fields", s.fields, p);
    write_arrays(f, "internal", s.internal, p);
  });
}

void read_checkpoint(const std::string& path, CheckpointMeta& meta, WorldState& s) { read_impl(path, meta, &s); }
void read_checkpoint_meta(const std::string& path, CheckpointMeta& meta) { read_impl(path, meta, nullptr); }

namespace {
void read_impl(const std::string& path, CheckpointMeta& meta, WorldState* st) {
  H5Quiet quiet;
  if (H5Fis_hdf5(path.c_str()) <= 0)
    throw ConfigError(fmt::format("checkpoint '{}' cannot be opened as an HDF5 file", path));
  hid_t fid = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (fid < 0) throw ConfigError(fmt::format("checkpoint '{}' cannot be opened", path));
  Id f(fid, H5Fclose);
  try {
    const int v = read_attr<int32_t>(f.id, "format_version", path);
    if (v != kFormatVersion)
      throw ConfigError(fmt::format("checkpoint '{}' has format version {}, this build reads {}", path, v,
                                    kFormatVersion));
    meta.frame = read_attr<int64_t>(f.id, "frame", path);
    meta.end_time = read_attr<double>(f.id, "end_time", path);
    meta.prev_splits = read_attr<int64_t>(f.id, "prev_splits", path);
    meta.prev_merges = read_attr<int64_t>(f.id, "prev_merges", path);
    meta.scene_toml = read_str_attr(f.id, "scene_toml", path);
    meta.backend = read_str_attr(f.id, "backend", path);
    if (!st) return;
    WorldState& s = *st;
    s.steps = read_attr<int64_t>(f.id, "steps", path);
    s.time = read_attr<double>(f.id, "time", path);
    s.capacity = read_attr<int64_t>(f.id, "capacity", path);
    s.total = read_attr<int64_t>(f.id, "total", path);
    s.fields = read_arrays(f.id, "fields", path);
    s.internal = read_arrays(f.id, "internal", path);
  } catch (const ConfigError&) {
    throw;
  } catch (const std::exception& e) {
    throw ConfigError(fmt::format("checkpoint '{}' is not readable: {}", path, e.what()));
  }
}
}  // namespace

std::vector<std::string> list_checkpoints(const std::string& out_dir) {
  std::vector<std::pair<int64_t, std::string>> found;
  std::error_code ec;
  const std::string dir = checkpoint_dir(out_dir);
  if (!fs::is_directory(dir, ec)) return {};
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    int64_t frame = 0;
    if (e.is_regular_file(ec) && parse_checkpoint_name(e.path().filename().string(), frame))
      found.emplace_back(frame, e.path().string());
  }
  std::sort(found.begin(), found.end());
  std::vector<std::string> out;
  for (auto& f : found) out.push_back(std::move(f.second));
  return out;
}

void prune_checkpoints(const std::string& out_dir, int64_t keep) {
  auto all = list_checkpoints(out_dir);
  for (size_t k = 0; k + size_t(std::max<int64_t>(keep, 1)) < all.size(); ++k) {
    std::error_code ec;
    fs::remove(all[k], ec);
  }
}

FrameSnapshot select_neighbourhood(const FrameSnapshot& all, const GuardTrip& t, double radius, size_t fallback) {
  const size_t n = all.count();
  std::vector<size_t> pick;
  bool finite = std::isfinite(t.pos[0]) && std::isfinite(t.pos[1]) && std::isfinite(t.pos[2]);
  size_t self = n;
  for (size_t i = 0; i < n; ++i)
    if (all.id[i] == t.id) self = i;
  if (finite) {
    const double r2 = radius * radius;
    for (size_t i = 0; i < n; ++i) {
      double d2 = 0;
      for (int a = 0; a < 3; ++a) {
        double d = double(all.position[3 * i + a]) - t.pos[a];
        d2 += d * d;
      }
      if (d2 <= r2 || i == self) pick.push_back(i);
    }
  } else if (self < n) {
    // Arrays are in cell order: the particles next to it in memory were its spatial
    // neighbours at the last sort.
    size_t lo = self > fallback / 2 ? self - fallback / 2 : 0, hi = std::min(n, lo + fallback + 1);
    for (size_t i = lo; i < hi; ++i) pick.push_back(i);
  }
  FrameSnapshot f;
  f.time = all.time;
  f.step = all.step;
  f.frame = all.frame;
  for (size_t i : pick) {
    for (int a = 0; a < 3; ++a) {
      f.position.push_back(all.position[3 * i + a]);
      f.velocity.push_back(all.velocity[3 * i + a]);
    }
    f.density.push_back(all.density[i]);
    f.pressure.push_back(all.pressure[i]);
    f.mass.push_back(all.mass[i]);
    f.h.push_back(all.h[i]);
    f.level.push_back(all.level[i]);
    f.id.push_back(all.id[i]);
    if (all.state.size() == n) f.state.push_back(all.state[i]);
    if (all.blend.size() == n) f.blend.push_back(all.blend[i]);
  }
  return f;
}

void write_failure(const std::string& path, const FailureDump& d) {
  write_atomic(path, [&](hid_t f, const std::string& p) {
    str_attr(f, "message", d.message, p);
    str_attr(f, "quantity", d.quantity, p);
    str_attr(f, "units", "SI", p);
    attr<double>(f, "value", d.value, p);
    attr<double>(f, "time", d.time, p);
    attr<int64_t>(f, "step", d.step, p);
    attr<double>(f, "radius", d.radius, p);
    attr<int64_t>(f, "offender_id", d.trip.id, p);
    attr<int64_t>(f, "offender_index", d.trip.index, p);
    attr<int32_t>(f, "offender_level", d.trip.level, p);
    attr<int64_t>(f, "offenders", d.trip.offenders, p);
    FrameSnapshot o;
    o.position.assign(d.trip.pos, d.trip.pos + 3);
    o.velocity.assign(d.trip.vel, d.trip.vel + 3);
    o.density = {d.trip.density};
    o.pressure = {d.trip.pressure};
    o.mass = {d.trip.mass};
    o.h = {d.trip.h};
    o.level = {int8_t(d.trip.level)};
    o.state = {int8_t(d.trip.state)};
    o.blend = {d.trip.blend};
    o.id = {d.trip.id};
    snapshot_group(f, "offender", o, p);
    snapshot_group(f, "neighbourhood", d.neighbourhood, p);
  });
}

}  // namespace sph
