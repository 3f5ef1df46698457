// Output of a run: HDF5 frames, XDMF index, static boundary file, CSV logs.
// See output.h for the file layout. Every whole file is written to NAME.tmp, flushed,
// fsync'ed, closed and renamed into place; the CSV logs are appended one flushed row at
// a time.
#include "core/io/output.h"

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
#include <limits>
#include <stdexcept>
#include <string_view>
#include <system_error>
#include <utility>

namespace sph {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void fail(const std::string& msg) { throw std::runtime_error(msg); }

std::string os_reason(int err) { return err != 0 ? std::strerror(err) : "unknown error"; }

// ---------------------------------------------------------------------------------------
// HDF5 error handling: automatic printing is off while our calls run; failures are turned
// into exceptions carrying the library's own description (which includes errno texts).

class H5Quiet {
 public:
  H5Quiet() {
    m_saved = H5Eget_auto2(H5E_DEFAULT, &m_func, &m_data) >= 0;
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~H5Quiet() {
    if (m_saved) H5Eset_auto2(H5E_DEFAULT, m_func, m_data);
  }
  H5Quiet(const H5Quiet&) = delete;
  H5Quiet& operator=(const H5Quiet&) = delete;

 private:
  H5E_auto2_t m_func = nullptr;
  void* m_data = nullptr;
  bool m_saved = false;
};

herr_t collect_error(unsigned, const H5E_error2_t* e, void* data) {
  auto* out = static_cast<std::vector<std::string>*>(data);
  if (e == nullptr || e->desc == nullptr || e->desc[0] == '\0') return 0;
  std::string d = e->desc;
  for (char& c : d)
    if (c == '\n' || c == '\r') c = ' ';
  while (!d.empty() && d.back() == ' ') d.pop_back();
  out->push_back(std::move(d));
  return 0;
}

// Innermost (most specific) HDF5 messages first, e.g. "unable to open file: ...,
// errno = 13, error message = 'Permission denied'".
std::string h5_detail() {
  std::vector<std::string> msgs;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, collect_error, &msgs);
  H5Eclear2(H5E_DEFAULT);
  if (msgs.empty()) return {};
  std::string s = ": ";
  const size_t keep = std::min<size_t>(msgs.size(), 2);
  for (size_t i = 0; i < keep; ++i) {
    if (i) s += "; ";
    s += msgs[i];
  }
  return s;
}

[[noreturn]] void h5_fail(const std::string& what) { fail("HDF5: " + what + h5_detail()); }

// Owning hid_t.
class H5Id {
 public:
  using Closer = herr_t (*)(hid_t);
  H5Id() = default;
  H5Id(hid_t id, Closer closer) : m_id(id), m_close(closer) {}
  H5Id(const H5Id&) = delete;
  H5Id& operator=(const H5Id&) = delete;
  H5Id(H5Id&& o) noexcept : m_id(std::exchange(o.m_id, H5I_INVALID_HID)), m_close(o.m_close) {}
  H5Id& operator=(H5Id&& o) noexcept {
    if (this != &o) {
      close();
      m_id = std::exchange(o.m_id, H5I_INVALID_HID);
      m_close = o.m_close;
    }
    return *this;
  }
  ~H5Id() { close(); }
  hid_t get() const { return m_id; }
  // Returns the closer's status (negative on failure); idempotent.
  herr_t close() {
    herr_t r = 0;
    if (m_id >= 0 && m_close != nullptr) r = m_close(m_id);
    m_id = H5I_INVALID_HID;
    return r;
  }

 private:
  hid_t m_id = H5I_INVALID_HID;
  Closer m_close = nullptr;
};

H5Id checked(hid_t id, H5Id::Closer closer, const std::string& what) {
  if (id < 0) h5_fail(what);
  return H5Id(id, closer);
}

template <class T>
struct H5Types;
template <>
struct H5Types<float> {
  static hid_t mem() { return H5T_NATIVE_FLOAT; }
  static hid_t file() { return H5T_IEEE_F32LE; }
  [[maybe_unused]] static constexpr H5T_class_t cls = H5T_FLOAT;
};
template <>
struct H5Types<double> {
  static hid_t mem() { return H5T_NATIVE_DOUBLE; }
  static hid_t file() { return H5T_IEEE_F64LE; }
  [[maybe_unused]] static constexpr H5T_class_t cls = H5T_FLOAT;
};
template <>
struct H5Types<int8_t> {
  static hid_t mem() { return H5T_NATIVE_INT8; }
  static hid_t file() { return H5T_STD_I8LE; }
  [[maybe_unused]] static constexpr H5T_class_t cls = H5T_INTEGER;
};
template <>
struct H5Types<int32_t> {
  static hid_t mem() { return H5T_NATIVE_INT32; }
  static hid_t file() { return H5T_STD_I32LE; }
  [[maybe_unused]] static constexpr H5T_class_t cls = H5T_INTEGER;
};
template <>
struct H5Types<int64_t> {
  static hid_t mem() { return H5T_NATIVE_INT64; }
  static hid_t file() { return H5T_STD_I64LE; }
  [[maybe_unused]] static constexpr H5T_class_t cls = H5T_INTEGER;
};

H5Id file_access_plist(const std::string& path) {
  H5Id fapl = checked(H5Pcreate(H5P_FILE_ACCESS), H5Pclose,
                      fmt::format("cannot create file access list for '{}'", path));
  // STRONG: H5Fclose really closes the file (and every object still open in it).
  if (H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_STRONG) < 0)
    h5_fail(fmt::format("cannot set close degree for '{}'", path));
  return fapl;
}

// File open/create failure: OS reason (when errno says one) plus HDF5's description.
[[noreturn]] void open_failed(const char* verb, const std::string& path, int err) {
  const std::string detail = h5_detail();
  std::string msg = fmt::format("cannot {} HDF5 file '{}'", verb, path);
  if (err != 0) msg += fmt::format(": {}", os_reason(err));
  if (!detail.empty()) msg += " (HDF5" + detail + ")";
  fail(msg);
}

H5Id open_h5_read(const std::string& path) {
  H5Id fapl = file_access_plist(path);
  errno = 0;
  const hid_t fid = H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get());
  if (fid < 0) open_failed("open", path, errno);
  return H5Id(fid, H5Fclose);
}

// rows x cols dataset (rank 1 when cols == 1). Zero rows make an empty dataset.
template <class T>
void write_dataset(hid_t loc, const std::string& file, const std::string& name, const T* data,
                   size_t rows, size_t cols) {
  const hsize_t dims[2] = {static_cast<hsize_t>(rows), static_cast<hsize_t>(cols)};
  const int rank = cols == 1 ? 1 : 2;
  H5Id space = checked(H5Screate_simple(rank, dims, nullptr), H5Sclose,
                       fmt::format("cannot create dataspace for dataset '{}' in '{}'", name, file));
  H5Id dset = checked(
      H5Dcreate2(loc, name.c_str(), H5Types<T>::file(), space.get(), H5P_DEFAULT, H5P_DEFAULT,
                 H5P_DEFAULT),
      H5Dclose, fmt::format("cannot create dataset '{}' in '{}'", name, file));
  if (rows * cols > 0 &&
      H5Dwrite(dset.get(), H5Types<T>::mem(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
    h5_fail(fmt::format("cannot write dataset '{}' in '{}'", name, file));
  if (dset.close() < 0) h5_fail(fmt::format("cannot close dataset '{}' in '{}'", name, file));
}

template <class T>
void write_dataset(hid_t loc, const std::string& file, const std::string& name,
                   const std::vector<T>& v, size_t rows, size_t cols) {
  write_dataset(loc, file, name, v.data(), rows, cols);
}

template <class T>
void write_scalar_attr(hid_t loc, const std::string& file, const char* name, T value) {
  H5Id space = checked(H5Screate(H5S_SCALAR), H5Sclose,
                       fmt::format("cannot create dataspace for attribute '{}' in '{}'", name, file));
  H5Id attr = checked(
      H5Acreate2(loc, name, H5Types<T>::file(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
      fmt::format("cannot create attribute '{}' in '{}'", name, file));
  if (H5Awrite(attr.get(), H5Types<T>::mem(), &value) < 0)
    h5_fail(fmt::format("cannot write attribute '{}' in '{}'", name, file));
  if (attr.close() < 0) h5_fail(fmt::format("cannot close attribute '{}' in '{}'", name, file));
}

// Variable-length UTF-8 string attribute (h5py reads it as str).
H5Id vlen_string_type(const std::string& file) {
  H5Id type = checked(H5Tcopy(H5T_C_S1), H5Tclose,
                      fmt::format("cannot create string type for '{}'", file));
  if (H5Tset_size(type.get(), H5T_VARIABLE) < 0 || H5Tset_cset(type.get(), H5T_CSET_UTF8) < 0)
    h5_fail(fmt::format("cannot set up string type for '{}'", file));
  return type;
}

void write_string_attr(hid_t loc, const std::string& file, const char* name,
                       const std::string& value) {
  H5Id type = vlen_string_type(file);
  H5Id space = checked(H5Screate(H5S_SCALAR), H5Sclose,
                       fmt::format("cannot create dataspace for attribute '{}' in '{}'", name, file));
  H5Id attr = checked(H5Acreate2(loc, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
                      H5Aclose, fmt::format("cannot create attribute '{}' in '{}'", name, file));
  const char* p = value.c_str();
  if (H5Awrite(attr.get(), type.get(), &p) < 0)
    h5_fail(fmt::format("cannot write attribute '{}' in '{}'", name, file));
  if (attr.close() < 0) h5_fail(fmt::format("cannot close attribute '{}' in '{}'", name, file));
}

// ---------------------------------------------------------------------------------------
// Reading.

template <class T>
T read_scalar_attr(hid_t loc, const std::string& file, const char* name) {
  H5Id attr = checked(H5Aopen(loc, name, H5P_DEFAULT), H5Aclose,
                      fmt::format("cannot open attribute '{}' in '{}'", name, file));
  H5Id space = checked(H5Aget_space(attr.get()), H5Sclose,
                       fmt::format("cannot get dataspace of attribute '{}' in '{}'", name, file));
  if (H5Sget_simple_extent_npoints(space.get()) != 1)
    fail(fmt::format("attribute '{}' in '{}' is not a scalar", name, file));
  T value{};
  if (H5Aread(attr.get(), H5Types<T>::mem(), &value) < 0)
    h5_fail(fmt::format("cannot read attribute '{}' in '{}'", name, file));
  return value;
}

// Reads a scalar string attribute, variable- or fixed-length.
std::string read_string_attr(hid_t loc, const std::string& file, const char* name) {
  const std::string what = fmt::format("attribute '{}' in '{}'", name, file);
  H5Id attr = checked(H5Aopen(loc, name, H5P_DEFAULT), H5Aclose, "cannot open " + what);
  H5Id ftype = checked(H5Aget_type(attr.get()), H5Tclose, "cannot get type of " + what);
  if (H5Tget_class(ftype.get()) != H5T_STRING) fail(what + " is not a string");
  H5Id space = checked(H5Aget_space(attr.get()), H5Sclose, "cannot get dataspace of " + what);
  if (H5Sget_simple_extent_npoints(space.get()) != 1) fail(what + " is not a scalar");
  const htri_t is_vlen = H5Tis_variable_str(ftype.get());
  if (is_vlen < 0) h5_fail("cannot inspect type of " + what);
  H5Id mtype = checked(H5Tcopy(H5T_C_S1), H5Tclose, "cannot create string type for " + what);
  if (H5Tset_cset(mtype.get(), H5Tget_cset(ftype.get())) < 0)
    h5_fail("cannot set up string type for " + what);
  if (is_vlen > 0) {
    if (H5Tset_size(mtype.get(), H5T_VARIABLE) < 0) h5_fail("cannot set up string type for " + what);
    char* p = nullptr;
    if (H5Aread(attr.get(), mtype.get(), &p) < 0) h5_fail("cannot read " + what);
    std::string s = p != nullptr ? p : "";
    if (p != nullptr) H5free_memory(p);
    return s;
  }
  const size_t n = H5Tget_size(ftype.get());
  if (n == 0) h5_fail("cannot get size of " + what);
  std::string s(n + 1, '\0');
  if (H5Tset_size(mtype.get(), n + 1) < 0 || H5Tset_strpad(mtype.get(), H5T_STR_NULLTERM) < 0)
    h5_fail("cannot set up string type for " + what);
  if (H5Aread(attr.get(), mtype.get(), s.data()) < 0) h5_fail("cannot read " + what);
  s.resize(std::strlen(s.c_str()));
  while (!s.empty() && s.back() == ' ') s.pop_back();  // space-padded strings
  return s;
}

// Reads a dataset of shape [rows] (cols == 1) or [rows, cols]. expected_rows < 0: any.
template <class T>
std::vector<T> read_dataset(hid_t loc, const std::string& file, const std::string& name,
                            size_t cols, long long expected_rows, size_t* rows_out = nullptr) {
  const std::string what = fmt::format("dataset '{}' in '{}'", name, file);
  H5Id dset = checked(H5Dopen2(loc, name.c_str(), H5P_DEFAULT), H5Dclose, "cannot open " + what);
  H5Id ftype = checked(H5Dget_type(dset.get()), H5Tclose, "cannot get type of " + what);
  if (H5Tget_class(ftype.get()) != H5Types<T>::cls)
    fail(fmt::format("{} has type class {}, expected {}", what,
                     static_cast<int>(H5Tget_class(ftype.get())), static_cast<int>(H5Types<T>::cls)));
  H5Id space = checked(H5Dget_space(dset.get()), H5Sclose, "cannot get dataspace of " + what);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  const int want_rank = cols == 1 ? 1 : 2;
  if (rank != want_rank)
    fail(fmt::format("{} has rank {}, expected {}", what, rank, want_rank));
  hsize_t dims[2] = {0, 0};
  if (H5Sget_simple_extent_dims(space.get(), dims, nullptr) < 0)
    h5_fail("cannot get dimensions of " + what);
  if (rank == 2 && dims[1] != cols)
    fail(fmt::format("{} has {} columns, expected {}", what, dims[1], cols));
  if (expected_rows >= 0 && dims[0] != static_cast<hsize_t>(expected_rows))
    fail(fmt::format("{} has {} rows, expected {}", what, dims[0], expected_rows));
  std::vector<T> v(static_cast<size_t>(dims[0]) * cols);
  if (!v.empty() &&
      H5Dread(dset.get(), H5Types<T>::mem(), H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
    h5_fail("cannot read " + what);
  if (rows_out != nullptr) *rows_out = static_cast<size_t>(dims[0]);
  return v;
}

bool link_exists(hid_t loc, const std::string& file, const char* name) {
  const htri_t e = H5Lexists(loc, name, H5P_DEFAULT);
  if (e < 0) h5_fail(fmt::format("cannot look up '{}' in '{}'", name, file));
  return e > 0;
}

// ---------------------------------------------------------------------------------------
// Atomic whole-file writes.

void remove_quietly(const std::string& path) {
  std::error_code ec;
  fs::remove(path, ec);
}

void fsync_path(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail(fmt::format("cannot open '{}' for fsync: {}", path, os_reason(errno)));
  if (::fsync(fd) != 0) {
    const int err = errno;
    ::close(fd);
    fail(fmt::format("cannot fsync '{}': {}", path, os_reason(err)));
  }
  ::close(fd);
}

void rename_into_place(const std::string& tmp, const std::string& path) {
  if (std::rename(tmp.c_str(), path.c_str()) != 0)
    fail(fmt::format("cannot rename '{}' to '{}': {}", tmp, path, os_reason(errno)));
}

void write_text_atomic(const std::string& path, std::string_view text) {
  const std::string tmp = path + ".tmp";
  errno = 0;
  std::FILE* fp = std::fopen(tmp.c_str(), "wb");
  if (fp == nullptr) fail(fmt::format("cannot create file '{}': {}", tmp, os_reason(errno)));
  int err = 0;
  if (!text.empty() && std::fwrite(text.data(), 1, text.size(), fp) != text.size()) err = errno;
  if (err == 0 && std::fflush(fp) != 0) err = errno;
  if (err == 0 && ::fsync(::fileno(fp)) != 0) err = errno;
  if (std::fclose(fp) != 0 && err == 0) err = errno;
  if (err != 0) {
    remove_quietly(tmp);
    fail(fmt::format("cannot write file '{}': {}", tmp, os_reason(err)));
  }
  try {
    rename_into_place(tmp, path);
  } catch (...) {
    remove_quietly(tmp);
    throw;
  }
}

// Creates path.tmp, lets fill() write into it, flushes, closes, fsyncs and renames.
template <class Fill>
void write_h5_atomic(const std::string& path, Fill&& fill) {
  H5Quiet quiet;
  const std::string tmp = path + ".tmp";
  try {
    {
      H5Id fapl = file_access_plist(tmp);
      errno = 0;
      const hid_t fid = H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get());
      if (fid < 0) open_failed("create", tmp, errno);
      H5Id file(fid, H5Fclose);
      fill(file.get(), tmp);
      if (H5Fflush(file.get(), H5F_SCOPE_LOCAL) < 0) h5_fail(fmt::format("cannot flush '{}'", tmp));
      if (file.close() < 0) h5_fail(fmt::format("cannot close '{}'", tmp));
    }
    fsync_path(tmp);
    rename_into_place(tmp, path);
  } catch (...) {
    remove_quietly(tmp);
    throw;
  }
}

void create_dirs(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) fail(fmt::format("cannot create directory '{}': {}", dir, ec.message()));
  if (!fs::is_directory(dir, ec))
    fail(fmt::format("cannot create directory '{}': {}", dir, os_reason(ENOTDIR)));
}

// ---------------------------------------------------------------------------------------
// Formatting.

// Exact integers (step counts, particle counts) print as integers; the rest with %.9g.
std::string format_value(double v) {
  if (std::isfinite(v) && v == std::trunc(v) && std::fabs(v) < 1e15) {
    return fmt::format("{:.0f}", v);
  }
  return fmt::format("{:.9g}", v);
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) {
    if (c == '"') q += '"';
    q += c;
  }
  q += '"';
  return q;
}

void check_size(const char* fn, const char* field, size_t got, size_t want, const char* expr) {
  if (got != want)
    fail(fmt::format("{}: {} has {} values, expected {} ({})", fn, field, got, want, expr));
}

void check_optional_size(const char* fn, const char* field, size_t got, size_t n) {
  if (got != 0 && got != n)
    fail(fmt::format("{}: {} has {} values, expected 0 (not written) or N = {}", fn, field, got, n));
}

std::FILE* as_file(void* p) { return static_cast<std::FILE*>(p); }

void close_csv(void*& p) {
  if (p != nullptr) std::fclose(as_file(p));
  p = nullptr;
}

// Opens path (truncating) and writes the header row.
void* open_csv(const std::string& path, const std::vector<std::string>& header) {
  errno = 0;
  std::FILE* fp = std::fopen(path.c_str(), "w");
  if (fp == nullptr) fail(fmt::format("cannot create file '{}': {}", path, os_reason(errno)));
  std::string line;
  for (size_t i = 0; i < header.size(); ++i) {
    if (i) line += ',';
    line += csv_field(header[i]);
  }
  line += '\n';
  if (std::fwrite(line.data(), 1, line.size(), fp) != line.size() || std::fflush(fp) != 0) {
    const int err = errno;
    std::fclose(fp);
    fail(fmt::format("cannot write file '{}': {}", path, os_reason(err)));
  }
  return fp;
}

void write_csv_line(void* p, const std::string& path, const std::string& line) {
  std::FILE* fp = as_file(p);
  if (std::fwrite(line.data(), 1, line.size(), fp) != line.size() || std::fflush(fp) != 0)
    fail(fmt::format("cannot write file '{}': {}", path, os_reason(errno)));
}

}  // namespace

std::string frame_rel_path(int64_t frame) { return fmt::format("frames/{:06d}.h5", frame); }

// ---------------------------------------------------------------------------------------

OutputWriter::OutputWriter(const std::string& out_dir, const std::string& resolved_scene_toml)
    : m_dir(out_dir) {
  if (m_dir.empty()) fail("OutputWriter: empty output directory");
  create_dirs(m_dir);
  create_dirs(m_dir + "/frames");
  write_text_atomic(m_dir + "/scene.resolved.toml", resolved_scene_toml);
}

OutputWriter::~OutputWriter() {
  close_csv(m_probes);
  close_csv(m_stats);
}

void OutputWriter::write_static(const StaticSnapshot& s) {
  constexpr const char* fn = "write_static";
  if (s.position.size() % 3 != 0)
    fail(fmt::format("{}: position has {} values, not a multiple of 3", fn, s.position.size()));
  const size_t m = s.position.size() / 3;
  check_size(fn, "volume", s.volume.size(), m, "M = position.size() / 3");
  check_size(fn, "object", s.object.size(), m, "M = position.size() / 3");
  std::string names;
  for (size_t i = 0; i < s.object_names.size(); ++i) {
    if (s.object_names[i].find(',') != std::string::npos)
      fail(fmt::format("{}: object name '{}' contains a comma", fn, s.object_names[i]));
    if (i) names += ',';
    names += s.object_names[i];
  }
  write_h5_atomic(m_dir + "/static.h5", [&](hid_t file, const std::string& path) {
    write_string_attr(file, path, "units", "SI");
    H5Id g = checked(H5Gcreate2(file, "boundary", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                     H5Gclose, fmt::format("cannot create group '/boundary' in '{}'", path));
    write_dataset(g.get(), path, "position", s.position, m, 3);
    write_dataset(g.get(), path, "volume", s.volume, m, 1);
    write_dataset(g.get(), path, "object", s.object, m, 1);
    write_string_attr(g.get(), path, "object_names", names);
    if (g.close() < 0) h5_fail(fmt::format("cannot close group '/boundary' in '{}'", path));
  });
}

void OutputWriter::write_frame(const FrameSnapshot& f) {
  constexpr const char* fn = "write_frame";
  const size_t n = f.count();
  if (f.frame < 0) fail(fmt::format("{}: negative frame number {}", fn, f.frame));
  if (!std::isfinite(f.time)) fail(fmt::format("{}: time {} is not finite", fn, f.time));
  if (n > static_cast<size_t>(std::numeric_limits<int32_t>::max()))
    fail(fmt::format("{}: {} particles exceed the int32 connectivity range", fn, n));
  check_size(fn, "position", f.position.size(), 3 * n, "3*N, N = id.size()");
  check_size(fn, "velocity", f.velocity.size(), 3 * n, "3*N, N = id.size()");
  check_size(fn, "density", f.density.size(), n, "N = id.size()");
  check_size(fn, "pressure", f.pressure.size(), n, "N = id.size()");
  check_size(fn, "mass", f.mass.size(), n, "N = id.size()");
  check_size(fn, "h", f.h.size(), n, "N = id.size()");
  check_size(fn, "level", f.level.size(), n, "N = id.size()");
  check_optional_size(fn, "state", f.state.size(), n);
  check_optional_size(fn, "blend", f.blend.size(), n);
  const bool has_state = !f.state.empty();
  const bool has_blend = !f.blend.empty();

  const std::string path = m_dir + "/" + frame_rel_path(f.frame);
  write_h5_atomic(path, [&](hid_t file, const std::string& p) {
    write_scalar_attr<double>(file, p, "time", f.time);
    write_scalar_attr<int64_t>(file, p, "step", f.step);
    write_scalar_attr<int64_t>(file, p, "frame", f.frame);
    write_string_attr(file, p, "units", "SI");
    H5Id g = checked(H5Gcreate2(file, "fluid", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose,
                     fmt::format("cannot create group '/fluid' in '{}'", p));
    write_dataset(g.get(), p, "position", f.position, n, 3);
    write_dataset(g.get(), p, "velocity", f.velocity, n, 3);
    write_dataset(g.get(), p, "density", f.density, n, 1);
    write_dataset(g.get(), p, "pressure", f.pressure, n, 1);
    write_dataset(g.get(), p, "mass", f.mass, n, 1);
    write_dataset(g.get(), p, "h", f.h, n, 1);
    write_dataset(g.get(), p, "level", f.level, n, 1);
    write_dataset(g.get(), p, "id", f.id, n, 1);
    std::vector<int32_t> conn(n);
    for (size_t i = 0; i < n; ++i) conn[i] = static_cast<int32_t>(i);
    write_dataset(g.get(), p, "connectivity", conn, n, 1);
    if (has_state) write_dataset(g.get(), p, "state", f.state, n, 1);
    if (has_blend) write_dataset(g.get(), p, "blend", f.blend, n, 1);
    if (g.close() < 0) h5_fail(fmt::format("cannot close group '/fluid' in '{}'", p));
  });

  const FrameEntry entry{f.frame, f.time, n, has_state, has_blend};
  bool replaced = false;
  for (auto& e : m_frames) {
    if (e.frame == f.frame) {
      e = entry;
      replaced = true;
    }
  }
  if (!replaced) m_frames.push_back(entry);
  write_xdmf();
}

void OutputWriter::write_xdmf() {
  std::string x;
  x += "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n";
  x += "<Xdmf Version=\"3.0\">\n";
  x += "  <Domain>\n";
  x += "    <Grid Name=\"fluid\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (const FrameEntry& e : m_frames) {
    const std::string file = frame_rel_path(e.frame);
    const size_t n = e.count;
    // Xdmf 3 maps NumberType="Char" Precision="1" to int8 ("Int" with Precision 1 would be
    // read as int32 by the Xdmf 3 library used by ParaView).
    auto item = [&](const char* ds, size_t cols, const char* type, int prec) {
      const std::string dims = cols == 1 ? fmt::format("{}", n) : fmt::format("{} {}", n, cols);
      return fmt::format(
          "<DataItem Dimensions=\"{}\" NumberType=\"{}\" Precision=\"{}\" Format=\"HDF\">"
          "{}:/fluid/{}</DataItem>",
          dims, type, prec, file, ds);
    };
    auto attribute = [&](const char* name, const char* atype, size_t cols, const char* type,
                         int prec) {
      return fmt::format(
          "        <Attribute Name=\"{}\" AttributeType=\"{}\" Center=\"Node\">\n"
          "          {}\n"
          "        </Attribute>\n",
          name, atype, item(name, cols, type, prec));
    };
    x += fmt::format("      <Grid Name=\"frame_{:06d}\" GridType=\"Uniform\">\n", e.frame);
    x += fmt::format("        <Time Value=\"{}\"/>\n", e.time);
    x += fmt::format(
        "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{}\" "
        "NodesPerElement=\"1\">\n          {}\n        </Topology>\n",
        n, item("connectivity", 1, "Int", 4));
    x += fmt::format("        <Geometry GeometryType=\"XYZ\">\n          {}\n        </Geometry>\n",
                     item("position", 3, "Float", 4));
    x += attribute("velocity", "Vector", 3, "Float", 4);
    x += attribute("density", "Scalar", 1, "Float", 4);
    x += attribute("pressure", "Scalar", 1, "Float", 4);
    x += attribute("mass", "Scalar", 1, "Float", 4);
    x += attribute("h", "Scalar", 1, "Float", 4);
    x += attribute("level", "Scalar", 1, "Char", 1);
    x += attribute("id", "Scalar", 1, "Int", 8);
    if (e.has_state) x += attribute("state", "Scalar", 1, "Char", 1);
    if (e.has_blend) x += attribute("blend", "Scalar", 1, "Float", 4);
    x += "      </Grid>\n";
  }
  x += "    </Grid>\n";
  x += "  </Domain>\n";
  x += "</Xdmf>\n";
  write_text_atomic(m_dir + "/fluid.xdmf", x);
}

void OutputWriter::set_probe_columns(const std::vector<std::string>& names) {
  close_csv(m_probes);
  m_probe_cols = names;
  std::vector<std::string> header;
  header.reserve(names.size() + 1);
  header.emplace_back("time");
  header.insert(header.end(), names.begin(), names.end());
  m_probes = open_csv(m_dir + "/probes.csv", header);
}

void OutputWriter::append_probes(double time, const std::vector<double>& values) {
  if (m_probes == nullptr) fail("append_probes: set_probe_columns was not called");
  if (values.size() != m_probe_cols.size())
    fail(fmt::format("append_probes: {} values for {} probe columns", values.size(),
                     m_probe_cols.size()));
  std::string line = format_value(time);
  for (double v : values) {
    line += ',';
    line += format_value(v);
  }
  line += '\n';
  write_csv_line(m_probes, m_dir + "/probes.csv", line);
}

void OutputWriter::set_stats_columns(const std::vector<std::string>& names) {
  close_csv(m_stats);
  m_stats_cols = names;
  m_stats = open_csv(m_dir + "/stats.csv", names);
}

void OutputWriter::append_stats(const std::vector<double>& values) {
  if (m_stats == nullptr) fail("append_stats: set_stats_columns was not called");
  if (values.size() != m_stats_cols.size())
    fail(fmt::format("append_stats: {} values for {} stats columns", values.size(),
                     m_stats_cols.size()));
  std::string line;
  for (size_t i = 0; i < values.size(); ++i) {
    if (i) line += ',';
    line += format_value(values[i]);
  }
  line += '\n';
  write_csv_line(m_stats, m_dir + "/stats.csv", line);
}

void OutputWriter::flush() {
  if (m_probes != nullptr && std::fflush(as_file(m_probes)) != 0)
    fail(fmt::format("cannot flush '{}/probes.csv': {}", m_dir, os_reason(errno)));
  if (m_stats != nullptr && std::fflush(as_file(m_stats)) != 0)
    fail(fmt::format("cannot flush '{}/stats.csv': {}", m_dir, os_reason(errno)));
}

void OutputWriter::resume(int64_t last_frame, size_t rows, const std::vector<std::string>& probe_cols,
                          const std::vector<std::string>& stats_cols) {
  // Frames: keep 0..last_frame, drop later ones (they are rewritten by the continued run).
  m_frames.clear();
  std::vector<std::pair<int64_t, std::string>> found;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(m_dir + "/frames", ec)) {
    const std::string name = e.path().filename().string();
    // A frame whose write was cut short (SIGKILL, power cut) left NNNNNN.h5.tmp: it never
    // became a frame, so it goes.
    if (name.size() == 13 && name.substr(6) == ".h5.tmp") {
      remove_quietly(e.path().string());
      continue;
    }
    if (name.size() != 9 || name.substr(6) != ".h5") continue;
    if (!std::all_of(name.begin(), name.begin() + 6, [](char c) { return c >= '0' && c <= '9'; })) continue;
    found.emplace_back(std::stoll(name.substr(0, 6)), e.path().string());
  }
  std::sort(found.begin(), found.end());
  {
    H5Quiet quiet;
    for (const auto& [frame, path] : found) {
      if (frame > last_frame) {
        remove_quietly(path);
        continue;
      }
      H5Id file = open_h5_read(path);
      H5Id g = checked(H5Gopen2(file.get(), "fluid", H5P_DEFAULT), H5Gclose,
                       fmt::format("cannot open group '/fluid' in '{}'", path));
      H5Id d = checked(H5Dopen2(g.get(), "id", H5P_DEFAULT), H5Dclose,
                       fmt::format("cannot open dataset 'id' in '{}'", path));
      H5Id s = checked(H5Dget_space(d.get()), H5Sclose, fmt::format("cannot get dataspace in '{}'", path));
      const hssize_t n = H5Sget_simple_extent_npoints(s.get());
      if (n < 0) h5_fail(fmt::format("cannot size dataset 'id' in '{}'", path));
      m_frames.push_back(FrameEntry{frame, read_scalar_attr<double>(file.get(), path, "time"), size_t(n),
                                    link_exists(g.get(), path, "state"), link_exists(g.get(), path, "blend")});
    }
  }
  write_xdmf();
  // CSV logs: header plus the first `rows` rows, then append.
  auto truncate_csv = [&](const std::string& path, const std::vector<std::string>& header, void*& handle) {
    std::string text;
    if (std::FILE* fp = std::fopen(path.c_str(), "rb")) {
      char buf[65536];
      size_t k;
      while ((k = std::fread(buf, 1, sizeof buf, fp)) > 0) text.append(buf, k);
      std::fclose(fp);
    }
    std::string head;
    for (size_t i = 0; i < header.size(); ++i) {
      if (i) head += ',';
      head += csv_field(header[i]);  // appended, not "," + field: GCC 12 warns falsely (-Wrestrict) on that
    }
    head += '\n';
    size_t pos = text.find('\n');
    if (pos == std::string::npos || text.compare(0, pos + 1, head) != 0)
      fail(fmt::format("cannot resume: '{}' is missing or its header differs from this run's columns", path));
    pos += 1;
    for (size_t r = 0; r < rows; ++r) {
      size_t nl = text.find('\n', pos);
      if (nl == std::string::npos)
        fail(fmt::format("cannot resume: '{}' has {} data rows, the checkpoint needs {}", path, r, rows));
      pos = nl + 1;
    }
    text.resize(pos);
    write_text_atomic(path, text);
    close_csv(handle);
    errno = 0;
    std::FILE* fp = std::fopen(path.c_str(), "a");
    if (fp == nullptr) fail(fmt::format("cannot open file '{}': {}", path, os_reason(errno)));
    handle = fp;
  };
  m_probe_cols = probe_cols;
  std::vector<std::string> ph{"time"};
  ph.insert(ph.end(), probe_cols.begin(), probe_cols.end());
  truncate_csv(m_dir + "/probes.csv", ph, m_probes);
  m_stats_cols = stats_cols;
  truncate_csv(m_dir + "/stats.csv", stats_cols, m_stats);
}

// ---------------------------------------------------------------------------------------

FrameSnapshot read_frame(const std::string& path) {
  H5Quiet quiet;
  H5Id file = open_h5_read(path);
  FrameSnapshot f;
  f.time = read_scalar_attr<double>(file.get(), path, "time");
  f.step = read_scalar_attr<int64_t>(file.get(), path, "step");
  f.frame = read_scalar_attr<int64_t>(file.get(), path, "frame");
  const std::string units = read_string_attr(file.get(), path, "units");
  if (units != "SI") fail(fmt::format("'{}': units are '{}', expected 'SI'", path, units));

  H5Id g = checked(H5Gopen2(file.get(), "fluid", H5P_DEFAULT), H5Gclose,
                   fmt::format("cannot open group '/fluid' in '{}'", path));
  const hid_t gid = g.get();
  size_t n = 0;
  f.id = read_dataset<int64_t>(gid, path, "id", 1, -1, &n);
  const auto rows = static_cast<long long>(n);
  f.position = read_dataset<float>(gid, path, "position", 3, rows);
  f.velocity = read_dataset<float>(gid, path, "velocity", 3, rows);
  f.density = read_dataset<float>(gid, path, "density", 1, rows);
  f.pressure = read_dataset<float>(gid, path, "pressure", 1, rows);
  f.mass = read_dataset<float>(gid, path, "mass", 1, rows);
  f.h = read_dataset<float>(gid, path, "h", 1, rows);
  f.level = read_dataset<int8_t>(gid, path, "level", 1, rows);
  if (link_exists(gid, path, "state")) f.state = read_dataset<int8_t>(gid, path, "state", 1, rows);
  if (link_exists(gid, path, "blend")) f.blend = read_dataset<float>(gid, path, "blend", 1, rows);
  return f;
}

StaticSnapshot read_static(const std::string& path) {
  H5Quiet quiet;
  H5Id file = open_h5_read(path);
  H5Id g = checked(H5Gopen2(file.get(), "boundary", H5P_DEFAULT), H5Gclose,
                   fmt::format("cannot open group '/boundary' in '{}'", path));
  StaticSnapshot s;
  size_t m = 0;
  s.position = read_dataset<float>(g.get(), path, "position", 3, -1, &m);
  s.volume = read_dataset<float>(g.get(), path, "volume", 1, static_cast<long long>(m));
  s.object = read_dataset<int32_t>(g.get(), path, "object", 1, static_cast<long long>(m));
  const std::string names = read_string_attr(g.get(), path, "object_names");
  size_t start = 0;
  while (!names.empty()) {
    const size_t comma = names.find(',', start);
    s.object_names.push_back(names.substr(start, comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return s;
}

}  // namespace sph
