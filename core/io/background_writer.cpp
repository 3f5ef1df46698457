#include "core/io/background_writer.h"

#include <cstdio>
#include <stdexcept>
#include <string>

namespace sph {

namespace {
std::string message_of(const std::exception_ptr& e) {
  try {
    std::rethrow_exception(e);
  } catch (const std::exception& x) {
    return x.what();
  } catch (...) {
    return "unknown error in an output job";
  }
}
}  // namespace

BackgroundWriter::BackgroundWriter(bool threaded, size_t max_pending)
    : m_threaded(threaded), m_max_pending(max_pending < 1 ? 1 : max_pending) {
  if (m_threaded) m_thread = std::thread([this] { loop(); });
}

BackgroundWriter::~BackgroundWriter() {
  if (!m_threaded) return;
  {
    std::lock_guard<std::mutex> lock(m_mutex);
    m_stop = true;
  }
  m_cv.notify_all();
  m_thread.join();  // loop() runs what is queued before it returns
  if (m_failure && !m_failure_reported)
    std::fprintf(stderr, "spindrift: output not written: %s\n", message_of(m_failure).c_str());
}

void BackgroundWriter::loop() {
  std::unique_lock<std::mutex> lock(m_mutex);
  for (;;) {
    m_cv.wait(lock, [&] { return m_stop || !m_queue.empty(); });
    if (m_queue.empty()) return;  // stopping, nothing left
    std::function<void()> job = std::move(m_queue.front());
    m_queue.pop_front();
    m_busy = true;
    m_cv.notify_all();  // room in the queue
    lock.unlock();
    std::exception_ptr failure;
    try {
      job();
    } catch (...) {
      failure = std::current_exception();
    }
    job = nullptr;  // frees the snapshot before the next one is taken
    lock.lock();
    m_busy = false;
    if (failure) {
      if (!m_failure) m_failure = failure;
      m_queue.clear();  // later files would most likely fail the same way; the error says why
    } else {
      ++m_completed;
    }
    m_cv.notify_all();
  }
}

void BackgroundWriter::rethrow_failure() {
  if (!m_failure) return;
  m_failure_reported = true;
  std::rethrow_exception(m_failure);
}

void BackgroundWriter::submit(std::function<void()> job) {
  if (!m_threaded) {
    job();
    std::lock_guard<std::mutex> lock(m_mutex);
    ++m_completed;
    return;
  }
  std::unique_lock<std::mutex> lock(m_mutex);
  rethrow_failure();
  m_cv.wait(lock, [&] { return m_failure || m_queue.size() < m_max_pending; });
  rethrow_failure();
  m_queue.push_back(std::move(job));
  if (m_queue.size() > m_peak) m_peak = m_queue.size();
  lock.unlock();
  m_cv.notify_all();
}

void BackgroundWriter::wait() {
  std::unique_lock<std::mutex> lock(m_mutex);
  m_cv.wait(lock, [&] { return m_queue.empty() && !m_busy; });
  rethrow_failure();
}

std::string BackgroundWriter::wait_quietly() {
  std::unique_lock<std::mutex> lock(m_mutex);
  m_cv.wait(lock, [&] { return m_queue.empty() && !m_busy; });
  if (!m_failure) return "";
  m_failure_reported = true;
  return message_of(m_failure);
}

size_t BackgroundWriter::completed() const {
  std::lock_guard<std::mutex> lock(m_mutex);
  return m_completed;
}
size_t BackgroundWriter::peak_pending() const {
  std::lock_guard<std::mutex> lock(m_mutex);
  return m_peak;
}

}  // namespace sph
