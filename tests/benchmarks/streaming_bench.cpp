// Latency from a guidance update (Server::publish) to its bytes read by headset clients on loopback: 4 clients at
// 60 Hz, with and without a fifth client that never reads (stalled). The clients are HeadsetClients on their own
// threads. Two figures: socket_* is the server's own, publish() to the update's last byte accepted by each
// client's socket (the "update to its bytes on the socket"); p50/p99/max add the client side (woken,
// read and parsed the GuidanceState STRING). publish_* is how long publish() held the caller (the tracking loop).
// All in ms over every client's updates.
//
// send_on_publish: 1 publish() writes the sockets itself, 0 it hands the update to the network thread (eventfd).
// one_core: 1 the publisher and the client threads share one core, 0 the scheduler places them. On loopback each
// client's bytes are delivered, and its reader woken, inside the server's send(); headsets on other machines cost
// the server no such wake-up. On this virtual machine waking a thread on the other (idle) vCPU sometimes costs the
// waker about 3 ms (perf: inside the hypervisor's interrupt enable under sock_def_readable / eventfd_write), which
// BM_WakeAThread measures in the same run as the baseline: with one_core the harness keeps its own wake-ups on
// one core, and the figure is the server's plus the local readers' turns on that core (a woken reader may run
// inside publish()).
#include <arpa/inet.h>
#include <benchmark/benchmark.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <thread>
#include <vector>

#include "base/time.h"
#include "model/mesh.h"
#include "streaming/headset_client.h"
#include "streaming/hologram.h"
#include "streaming/server.h"

namespace {

using namespace hipnav;
using namespace hipnav::streaming;

constexpr int kClients = 4;
constexpr int kUpdates = 600;  // 10 s at 60 Hz

StreamUpdate sampleUpdate(int i) {
  StreamUpdate u;
  u.timestamp_s = i / 60.0;
  u.anchor_from_femur = geometry::Rigid3::fromAxisAngle({0.1, 0.2, 0.3}, {10, 20, 500});
  u.anchor_from_drill = geometry::Rigid3::fromAxisAngle({0.01 * i, 0.2, 0.3}, {15, 25, 480});
  u.anchor_from_arrow = geometry::Rigid3::fromAxisAngle({0.1, 0.2, 0.3}, {12, 22, 505});
  u.head = ArrowState::green;
  u.shaft = ArrowState::red;
  u.position_error_mm = 1.5;
  u.angle_error_deg = 3.0;
  u.stage = 6;
  u.stage_name = "navigate";
  u.navigating = true;
  return u;
}

// The benchmark's threads pinned to one CPU, and back to the mask they started with.
bool pinToCpu(int cpu) {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  return pthread_setaffinity_np(pthread_self(), sizeof set, &set) == 0;
}

cpu_set_t currentMask() {
  cpu_set_t m;
  CPU_ZERO(&m);
  pthread_getaffinity_np(pthread_self(), sizeof m, &m);
  return m;
}
const cpu_set_t kStartMask = currentMask();  // the main thread's, before any benchmark ran

void unpin() {
  pthread_setaffinity_np(pthread_self(), sizeof kStartMask, &kStartMask);
}

// Another CPU the process may run on, or -1.
int otherCpu(int cpu) {
  for (int c = 0; c < CPU_SETSIZE; ++c)
    if (c != cpu && CPU_ISSET(c, &kStartMask)) return c;
  return -1;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
}

// The baseline: the machine's cost of handing something to a thread that sleeps, at 60 Hz like the updates.
// write_* is the waker's eventfd write, wake_* the write to the sleeper's return from poll.
void BM_WakeAThread(benchmark::State& state) {
  const bool other_core = state.range(0) != 0;
  const int cpu = sched_getcpu();
  const int sleeper_cpu = other_core ? otherCpu(cpu) : cpu;
  if (sleeper_cpu < 0) {
    state.SkipWithError("one CPU only: no other core to wake a thread on");
    return;
  }
  for (auto _ : state) {
    const int fd = ::eventfd(0, EFD_NONBLOCK);
    std::atomic<Clock::rep> written{0};
    std::atomic<bool> done{false};
    std::vector<double> wake_ms, write_ms;
    std::thread sleeper([&] {
      pinToCpu(sleeper_cpu);
      pollfd p{fd, POLLIN, 0};
      while (!done) {
        if (::poll(&p, 1, 100) != 1) continue;
        const TimePoint now = Clock::now();
        std::uint64_t value;
        [[maybe_unused]] const ssize_t n = ::read(fd, &value, sizeof value);
        wake_ms.push_back(toMilliseconds(now - TimePoint(Duration(written.load()))));
      }
    });
    if (!pinToCpu(cpu)) state.SkipWithError("cannot pin the waker");
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    const TimePoint start = Clock::now();
    for (int i = 1; i <= kUpdates; ++i) {
      std::this_thread::sleep_until(start + fromMilliseconds(i * 1000.0 / 60.0));
      const TimePoint before = Clock::now();
      written = before.time_since_epoch().count();
      const std::uint64_t one = 1;
      [[maybe_unused]] const ssize_t n = ::write(fd, &one, sizeof one);
      write_ms.push_back(toMilliseconds(Clock::now() - before));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    done = true;
    sleeper.join();
    unpin();
    ::close(fd);
    state.counters["wake_p50_ms"] = percentile(wake_ms, 0.5);
    state.counters["wake_p99_ms"] = percentile(wake_ms, 0.99);
    state.counters["write_p99_ms"] = percentile(write_ms, 0.99);
    state.counters["write_max_ms"] = percentile(write_ms, 1.0);
  }
}
BENCHMARK(BM_WakeAThread)->ArgName("other_core")->Arg(0)->Arg(1)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_PublishToClients(benchmark::State& state) {
  const bool with_stalled = state.range(0) != 0;
  const bool send_on_publish = state.range(1) != 0;
  const bool one_core = state.range(2) != 0;
  const int cpu = sched_getcpu();
  ServerOptions o;
  o.port = 0;
  o.max_clients = kClients + 1;
  o.stall_timeout_s = 1000;  // the stalled client stays connected (skipped) for the whole run: the worst case
  o.femur_model = model::loadMesh(std::string(HIPNAV_SOURCE_DIR) + "/resources/models/femur_right_mm.stl");
  o.arrow_model = makeArrowMesh();
  o.send_on_publish = send_on_publish;
  for (auto _ : state) {
    Server server(o);
    int stalled = -1;
    if (with_stalled) {
      stalled = ::socket(AF_INET, SOCK_STREAM, 0);
      const int small = 4096;
      setsockopt(stalled, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
      sockaddr_in a{};
      a.sin_family = AF_INET;
      a.sin_port = htons(static_cast<std::uint16_t>(server.port()));
      inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
      if (::connect(stalled, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) state.SkipWithError("stalled connect failed");
    }
    std::vector<std::atomic<Clock::rep>> published(kUpdates + 1);  // steady-clock ticks; atomics: read by the clients
    std::vector<std::vector<double>> latency_ms(kClients);
    std::atomic<int> ready{0};
    constexpr int kWarmUp = 60;
    const std::uint64_t sequence_base = kWarmUp;  // publish numbers from 1: the warm-up is 1..60
    std::vector<std::thread> threads;
    for (int c = 0; c < kClients; ++c)
      threads.emplace_back([&, c] {
        if (one_core && !pinToCpu(cpu)) state.SkipWithError("cannot pin the publisher");
        HeadsetClient client;
        if (client.connect("127.0.0.1", server.port())) return;
        ++ready;
        latency_ms[c].reserve(kUpdates);
        while (auto u = client.receiveUpdate(3.0)) {
          const TimePoint now = Clock::now();
          if (u->state.sequence <= sequence_base) continue;  // warm-up
          const std::uint64_t k = u->state.sequence - sequence_base;
          if (k > kUpdates) break;
          latency_ms[c].push_back(toMilliseconds(now - TimePoint(Duration(published[k].load()))));
          if (k == kUpdates) break;
        }
      });
    while (ready < kClients) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    if (one_core && !pinToCpu(cpu)) state.SkipWithError("cannot pin the publisher");
    // Warm-up: every client has its models and the first updates.
    for (int i = 0; i < kWarmUp; ++i) {
      server.publish(sampleUpdate(i));
      std::this_thread::sleep_for(std::chrono::milliseconds(16));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    server.takeSendLatenciesMs();  // drop the warm-up's
    std::vector<double> publish_ms;
    const TimePoint start = Clock::now();
    for (int i = 1; i <= kUpdates; ++i) {
      std::this_thread::sleep_until(start + fromMilliseconds(i * 1000.0 / 60.0));
      const TimePoint before = Clock::now();
      published[i] = before.time_since_epoch().count();
      server.publish(sampleUpdate(i));
      publish_ms.push_back(toMilliseconds(Clock::now() - before));
    }
    for (auto& t : threads) t.join();
    unpin();
    state.counters["publish_p99_ms"] = percentile(publish_ms, 0.99);
    state.counters["publish_max_ms"] = percentile(publish_ms, 1.0);
    std::vector<double> all;
    for (const auto& l : latency_ms) all.insert(all.end(), l.begin(), l.end());
    if (all.empty()) {
      state.SkipWithError("no updates received");
      break;
    }
    state.counters["p50_ms"] = percentile(all, 0.50);
    state.counters["p99_ms"] = percentile(all, 0.99);
    state.counters["max_ms"] = percentile(all, 1.0);
    state.counters["received"] = static_cast<double>(all.size());
    state.counters["expected"] = kClients * kUpdates;
    // The server's own figure: publish() to the update's last byte accepted by each client's socket.
    const std::vector<double> sent = server.takeSendLatenciesMs();
    state.counters["socket_p50_ms"] = percentile(sent, 0.50);
    state.counters["socket_p99_ms"] = percentile(sent, 0.99);
    state.counters["socket_max_ms"] = percentile(sent, 1.0);
    state.counters["socket_samples"] = static_cast<double>(sent.size());
    std::uint64_t skipped = 0;
    for (const ClientInfo& ci : server.clients()) skipped += ci.updates_skipped;
    state.counters["skipped"] = static_cast<double>(skipped);
    if (stalled >= 0) ::close(stalled);
  }
}
BENCHMARK(BM_PublishToClients)->ArgNames({"stalled", "send_on_publish", "one_core"})->ArgsProduct({{0, 1}, {1, 0}, {1, 0}})->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
