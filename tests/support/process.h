// A child process for the CLI tests: a server (serve, hl2ss-emulate) running while the test talks to it.
#pragma once

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <optional>
#include <string>

namespace hipnav::testing {

// A child process (through sh -c 'exec ...') whose stdout and stderr come back through one pipe.
class Process {
 public:
  explicit Process(const std::string& command) {
    int fds[2];
    if (pipe(fds) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(fds[1], 1);
      dup2(fds[1], 2);
      close(fds[0]);
      close(fds[1]);
      execl("/bin/sh", "sh", "-c", ("exec " + command).c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    close(fds[1]);
    out_ = fdopen(fds[0], "r");
  }
  ~Process() {
    if (pid_ > 0 && !waited_) {
      kill(pid_, SIGKILL);
      wait();
    }
    if (out_) fclose(out_);
  }
  // The next line of output (without the newline), or nullopt at the end.
  std::optional<std::string> line() {
    char buffer[8192];
    if (!out_ || !fgets(buffer, sizeof buffer, out_)) return std::nullopt;
    std::string s(buffer);
    if (!s.empty() && s.back() == '\n') s.pop_back();
    output_ += s + "\n";
    return s;
  }
  std::string rest() {
    while (line()) {
    }
    return output_;
  }
  int wait() {
    int status = 0;
    waitpid(pid_, &status, 0);
    waited_ = true;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  void signal(int sig) { kill(pid_, sig); }
  const std::string& output() const { return output_; }

 private:
  pid_t pid_ = -1;
  FILE* out_ = nullptr;
  std::string output_;
  bool waited_ = false;
};

}  // namespace hipnav::testing
