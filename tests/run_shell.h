// Runs a shell command for the tests of the programs (spindrift, the EGL probe): its exit
// code (128 + the signal's number when a signal ended it, -1 when it could not start)
// and everything it printed on stdout (append "2>&1" to the command for stderr too).
#pragma once
#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace spindrift_test {

struct Result {
  int code;
  std::string out;
};

inline Result run_shell(const std::string& cmd) {
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return {-1, ""};
  std::string out;
  char buf[4096];
  size_t k;
  while ((k = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, k);
  const int st = pclose(p);
  return {WIFEXITED(st) ? WEXITSTATUS(st) : WIFSIGNALED(st) ? 128 + WTERMSIG(st) : -1, out};
}

#ifdef SPINDRIFT_BIN
// The spindrift program with these arguments, stderr merged into the output.
inline Result run(const std::string& args) { return run_shell(std::string(SPINDRIFT_BIN) + " " + args + " 2>&1"); }
#endif

}  // namespace spindrift_test
