// Writes output files on a thread of their own while the simulation goes on (host side,
// no CUDA). The run loop downloads a frame or a checkpoint state (that part needs the
// device and stays on the caller's thread), then hands the file writing (HDF5, fsync,
// rename) over as a job. Jobs run one at a time in the order they were submitted, so
// a checkpoint of frame f is on disk only after frame f is, as --resume expects.
//
// - At most `max_pending` jobs wait: submit() blocks while the queue is full, which
//   bounds the host memory held by queued snapshots.
// - A job that throws stops the queue: later jobs are dropped, and the first failure is
//   rethrown, with its message, by the next submit() or wait() on the caller's thread.
// - The destructor runs every job still queued (no finished frame is lost when the run
//   stops on an error); a failure there is printed to stderr, not thrown.
// - With `threaded = false` every job runs inside submit() (the same files, written
//   before the next step; [output] background_writes = false).
//
// Jobs that call HDF5 must be the only HDF5 users while they run: the caller waits
// (wait_quietly) before it uses HDF5 itself, because the library is not built thread-safe.
#pragma once
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

namespace sph {

class BackgroundWriter {
 public:
  explicit BackgroundWriter(bool threaded = true, size_t max_pending = 2);
  ~BackgroundWriter();
  BackgroundWriter(const BackgroundWriter&) = delete;
  BackgroundWriter& operator=(const BackgroundWriter&) = delete;

  // Queues job (runs it at once when not threaded). Rethrows an earlier job's failure.
  void submit(std::function<void()> job);
  // Until every submitted job has run; rethrows the first failure.
  void wait();
  // Until every submitted job has run or been dropped; never throws. Returns the first
  // failure's message ("" when none).
  std::string wait_quietly();

  // Jobs run so far, and the most that were ever waiting at once (tests).
  size_t completed() const;
  size_t peak_pending() const;

 private:
  void loop();
  void rethrow_failure();  // caller holds m_mutex
  const bool m_threaded;
  const size_t m_max_pending;
  mutable std::mutex m_mutex;
  std::condition_variable m_cv;  // queue changed: a job added, taken or finished, or stop
  std::deque<std::function<void()>> m_queue;
  bool m_busy = false;  // the worker is running a job
  bool m_stop = false;
  std::exception_ptr m_failure;
  bool m_failure_reported = false;
  size_t m_completed = 0, m_peak = 0;
  std::thread m_thread;
};

}  // namespace sph
