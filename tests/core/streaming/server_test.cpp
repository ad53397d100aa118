// The OpenIGTLink server with real sockets on ephemeral ports: models then updates, pairing, the allow-list and the
// client bound, malformed input, a stalled client, and the UDP datagrams.
#include "streaming/server.h"

#include <arpa/inet.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>

#include "base/error.h"
#include "base/time.h"
#include "model/primitives.h"
#include "streaming/datagram.h"
#include "streaming/headset_client.h"
#include "streaming/hologram.h"
#include "streaming/igtl_codec.h"

namespace hipnav::streaming {
namespace {

using ::testing::HasSubstr;

ServerOptions localOptions() {
  ServerOptions o;
  o.port = 0;
  o.pairing_code = "4711";
  o.femur_model = model::makeSphere(20.0);
  o.arrow_model = makeArrowMesh();
  return o;
}

StreamUpdate update(double t) {
  StreamUpdate u;
  u.timestamp_s = t;
  u.anchor_from_femur = geometry::Rigid3::fromAxisAngle({0, 0, t}, {t, 2 * t, 3});
  u.anchor_from_drill = geometry::Rigid3::translation({0, 0, 100 + t});
  u.head = ArrowState::red;
  u.shaft = ArrowState::green;
  u.position_error_mm = 4 + t;
  u.angle_error_deg = 1;
  u.stage = 6;
  u.stage_name = "navigate";
  u.navigating = true;
  return u;
}

// Waits for the reply to `command` among the client's replies.
// The waits are generous (a loaded machine can stall a thread for seconds); only a failing test waits them out.
std::string waitReply(HeadsetClient& c, const std::string& command, double timeout_s = 30) {
  const TimePoint deadline = Clock::now() + fromMilliseconds(timeout_s * 1000);
  while (Clock::now() < deadline) {
    for (const std::string& r : c.replies())
      if (r.find("\"command\":\"" + command + "\"") != std::string::npos) return r;
    // receive() hands every message back (receiveUpdate keeps replies itself): keep the replies here.
    if (std::optional<IgtlMessage> m = c.receive(0.05); m && m->text && m->device_name == kReplyName) c.replies().push_back(*m->text);
  }
  return "";
}

bool waitFor(const std::function<bool()>& condition, double timeout_s = 30) {
  const TimePoint deadline = Clock::now() + fromMilliseconds(timeout_s * 1000);
  while (Clock::now() < deadline) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return condition();
}

TEST(Server, AClientGetsTheModelsThenEachUpdate) {
  Server server(localOptions());
  ASSERT_GT(server.port(), 0);
  HeadsetClient client;
  ASSERT_FALSE(client.connect("127.0.0.1", server.port()));
  ASSERT_TRUE(waitFor([&] { return server.clients().size() == 1; }));
  for (int i = 1; i <= 3; ++i) server.publish(update(i));
  for (int i = 1; i <= 3; ++i) {
    const std::optional<HeadsetUpdate> u = client.receiveUpdate(3);
    ASSERT_TRUE(u) << client.lastError();
    EXPECT_EQ(u->state.sequence, static_cast<std::uint64_t>(i));
    EXPECT_DOUBLE_EQ(*u->state.position_error_mm, 4.0 + i);
    EXPECT_EQ(u->state.head, ArrowState::red);
    ASSERT_TRUE(u->state.anchor_from_femur);
    EXPECT_LT((u->state.anchor_from_femur->matrix() - update(i).anchor_from_femur->matrix()).cwiseAbs().maxCoeff(), 1e-4);
    ASSERT_TRUE(u->state.anchor_from_drill);
    EXPECT_FALSE(u->state.anchor_from_arrow);
    EXPECT_EQ(u->tracking_elements, 2u);
  }
  EXPECT_EQ(client.modelsReceived(), 2u);
  EXPECT_EQ(client.modelPoints().at(kFemurModelName), model::makeSphere(20.0).vertices.size());
  EXPECT_EQ(client.modelPoints().at(kArrowModelName), makeArrowMesh().vertices.size());
}

std::string metadataValue(const IgtlMetadata& metadata, const std::string& key) {
  for (const auto& [k, v] : metadata)
    if (k == key) return v;
  return "(none)";
}

// OpenIGTLink protocol 3 (3D Slicer 5, the HoloLens receivers): a client that speaks it is answered in it, with the
// metadata; a protocol-1 client beside it stays as it is.
TEST(Server, EachClientIsAnsweredInTheProtocolItSpeaks) {
  Server server(localOptions());
  HeadsetClient v1_client, v3_client;
  ASSERT_FALSE(v1_client.connect("127.0.0.1", server.port()));
  ASSERT_FALSE(v3_client.connect("127.0.0.1", server.port()));
  ASSERT_TRUE(waitFor([&] { return server.clients().size() == 2; }));
  v3_client.setFraming(IgtlFraming::v3);
  ASSERT_TRUE(v3_client.send("status"));
  std::optional<IgtlMessage> reply;
  int models_in_protocol_1 = 0;  // sent at connect, before it spoke: protocol 1 (every receiver reads it)
  for (int i = 0; i < 100 && !reply; ++i)
    if (auto m = v3_client.receive(0.3)) {
      models_in_protocol_1 += m->type == "POLYDATA" && m->header_version == 1;
      if (m->device_name == kReplyName && m->text && m->text->find("status") != std::string::npos) reply = m;
    }
  ASSERT_TRUE(reply) << v3_client.lastError();
  EXPECT_EQ(reply->header_version, 2);
  EXPECT_EQ(metadataValue(reply->metadata, "MRMLNodeName"), kReplyName);
  ASSERT_TRUE(waitFor([&] {
    const auto c = server.clients();
    return std::count_if(c.begin(), c.end(), [](const ClientInfo& i) { return i.openigtlink_protocol == 3; }) == 1;
  }));
  server.publish(update(1));
  const std::optional<HeadsetUpdate> a = v1_client.receiveUpdate(30), b = v3_client.receiveUpdate(30);
  ASSERT_TRUE(a) << v1_client.lastError();
  ASSERT_TRUE(b) << v3_client.lastError();
  EXPECT_EQ(a->header_version, 1);
  EXPECT_TRUE(a->metadata.empty());
  EXPECT_EQ(b->header_version, 2);
  EXPECT_EQ(b->state.sequence, a->state.sequence);
  EXPECT_EQ(b->state.position_error_mm, a->state.position_error_mm);
  EXPECT_EQ(b->transforms, a->transforms);
  EXPECT_EQ(metadataValue(b->metadata.at(kFemurToAnchor), "TransformStatus"), "OK");
  EXPECT_EQ(metadataValue(b->metadata.at(kStateName), "GuidanceShaft"), "green");
  EXPECT_EQ(v1_client.modelsReceived(), 2u);
  EXPECT_EQ(models_in_protocol_1, 2);
}

// --openigtlink-version 3: a receiver that never sends (a HoloLens app that only listens) gets protocol 3 from the
// first byte, the models included.
TEST(Server, AServerSetToProtocol3AnswersEveryClientInIt) {
  ServerOptions o = localOptions();
  o.openigtlink_version = 3;
  Server server(o);
  HeadsetClient client;
  ASSERT_FALSE(client.connect("127.0.0.1", server.port()));
  ASSERT_TRUE(waitFor([&] { return server.clients().size() == 1; }));
  server.publish(update(1));
  const std::optional<HeadsetUpdate> u = client.receiveUpdate(30);
  ASSERT_TRUE(u) << client.lastError();
  EXPECT_EQ(u->header_version, 2);
  EXPECT_EQ(client.modelsReceived(), 2u);
  EXPECT_EQ(client.modelPoints().at(kFemurModelName), model::makeSphere(20.0).vertices.size());
  o.openigtlink_version = 2;
  EXPECT_THROW(o.validate(), InvalidInput);
}

// send_on_publish: each client's socket has taken the update when publish() returns (the server's latency sample
// is recorded before it returns); a network thread's turn at the same moment hands the update over instead, rarely.
TEST(Server, TheUpdateIsOnEveryClientsSocketWhenPublishReturns) {
  Server server(localOptions());
  HeadsetClient first, second;
  ASSERT_FALSE(first.connect("127.0.0.1", server.port()));
  ASSERT_FALSE(second.connect("127.0.0.1", server.port()));
  ASSERT_TRUE(waitFor([&] { return server.clients().size() == 2; }));
  server.publish(update(0));
  ASSERT_TRUE(first.receiveUpdate(3) && second.receiveUpdate(3));  // the models are read
  int sent_within_publish = 0;
  for (int i = 1; i <= 20; ++i) {
    server.takeSendLatenciesMs();  // also a handed-over update's, recorded late (the clients received it below)
    const TimePoint before = Clock::now();
    server.publish(update(i));
    const double publish_ms = toMilliseconds(Clock::now() - before);
    const std::vector<double> sent = server.takeSendLatenciesMs();
    if (sent.size() == 2 && std::all_of(sent.begin(), sent.end(), [&](double ms) { return ms <= publish_ms; }))
      ++sent_within_publish;
    for (HeadsetClient* c : {&first, &second}) {
      const std::optional<HeadsetUpdate> u = c->receiveUpdate(3);
      ASSERT_TRUE(u) << c->lastError();
      EXPECT_EQ(u->state.sequence, static_cast<std::uint64_t>(i + 1));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_GE(sent_within_publish, 18);
}

// Handed over to the network thread (send_on_publish off, or its turn holds the clients): delivered all the same.
TEST(Server, UpdatesHandedToTheNetworkThreadArriveToo) {
  ServerOptions o = localOptions();
  o.send_on_publish = false;
  Server server(o);
  HeadsetClient client;
  ASSERT_FALSE(client.connect("127.0.0.1", server.port()));
  ASSERT_TRUE(waitFor([&] { return server.clients().size() == 1; }));
  for (int i = 1; i <= 3; ++i) {
    server.publish(update(i));
    const std::optional<HeadsetUpdate> u = client.receiveUpdate(3);
    ASSERT_TRUE(u) << client.lastError();
    EXPECT_EQ(u->state.sequence, static_cast<std::uint64_t>(i));
    EXPECT_DOUBLE_EQ(*u->state.position_error_mm, 4.0 + i);
  }
}

// Two threads publishing at once: one sends while the other's update is handed over; a client never sees an older
// update after a newer one, and the newest arrives.
TEST(Server, UpdatesPublishedFromTwoThreadsArriveInSequenceOrder) {
  Server server(localOptions());
  HeadsetClient client;
  ASSERT_FALSE(client.connect("127.0.0.1", server.port()));
  ASSERT_TRUE(waitFor([&] { return server.clients().size() == 1; }));
  constexpr int kEach = 2000;
  std::atomic<std::uint64_t> highest{0};
  auto publisher = [&] {
    for (int i = 0; i < kEach; ++i) {
      const std::uint64_t s = server.publish(update(i));
      for (std::uint64_t h = highest.load(); s > h && !highest.compare_exchange_weak(h, s);) {
      }
    }
  };
  std::thread a(publisher), b(publisher);
  std::vector<std::uint64_t> received;
  const TimePoint deadline = Clock::now() + std::chrono::seconds(20);
  while (Clock::now() < deadline && (received.empty() || received.back() < 2 * kEach)) {
    const std::optional<HeadsetUpdate> u = client.receiveUpdate(3);
    if (!u) break;
    received.push_back(u->state.sequence);
  }
  a.join();
  b.join();
  ASSERT_FALSE(received.empty()) << client.lastError();
  EXPECT_EQ(highest.load(), 2u * kEach);
  EXPECT_EQ(received.back(), 2u * kEach);
  EXPECT_TRUE(std::adjacent_find(received.begin(), received.end(), std::greater_equal<>()) == received.end())
      << "strictly increasing";
}

TEST(Server, OnlyThePairedHeadsetCommands) {
  Server server(localOptions());
  HeadsetClient headset, watcher;
  ASSERT_FALSE(headset.connect("127.0.0.1", server.port()));
  ASSERT_FALSE(watcher.connect("127.0.0.1", server.port()));
  ASSERT_TRUE(headset.send("next"));
  EXPECT_THAT(waitReply(headset, "next"), HasSubstr("not paired"));
  ASSERT_TRUE(headset.send("pair 0000"));
  EXPECT_THAT(waitReply(headset, "pair"), HasSubstr("wrong pairing code"));
  headset.replies().clear();
  ASSERT_TRUE(headset.send("pair 4711"));
  EXPECT_THAT(waitReply(headset, "pair"), HasSubstr("\"accepted\":true"));
  ASSERT_TRUE(watcher.send("pair 4711"));
  EXPECT_THAT(waitReply(watcher, "pair"), HasSubstr("another headset is paired"));
  ASSERT_TRUE(watcher.send("register"));
  EXPECT_THAT(waitReply(watcher, "register"), HasSubstr("not paired"));
  ASSERT_TRUE(headset.send("select_roi 1 2 3 40"));
  std::vector<ServerCommand> commands;
  ASSERT_TRUE(waitFor([&] {
    for (auto& c : server.takeCommands()) commands.push_back(c);
    return !commands.empty();
  }));
  ASSERT_EQ(commands.size(), 1u);  // the watcher's command never reached the loop
  EXPECT_EQ(commands[0].text, "select_roi 1 2 3 40");
  server.reply(commands[0], false, "the robot is not connected");
  EXPECT_THAT(waitReply(headset, "select_roi 1 2 3 40"), HasSubstr("the robot is not connected"));
  EXPECT_TRUE(watcher.replies().end() ==
              std::find_if(watcher.replies().begin(), watcher.replies().end(),
                           [](const std::string& r) { return r.find("select_roi") != std::string::npos; }));
}

TEST(Server, TooManyWrongCodesDisconnect) {
  ServerOptions o = localOptions();
  o.max_pairing_attempts = 2;
  Server server(o);
  HeadsetClient c;
  ASSERT_FALSE(c.connect("127.0.0.1", server.port()));
  c.send("pair 1");
  c.send("pair 2");
  ASSERT_TRUE(waitFor([&] {
    c.receive(0.01);
    return !c.connected();
  }));
}

int rawConnect(int port, int receive_buffer = 0) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (receive_buffer > 0) setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &receive_buffer, sizeof receive_buffer);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// Reads until the server closes (0) or nothing comes for timeout_ms; the bytes read.
Bytes readUntilClosed(int fd, int timeout_ms, bool* closed) {
  Bytes all;
  std::uint8_t buffer[65536];
  pollfd p{fd, POLLIN, 0};
  *closed = false;
  while (::poll(&p, 1, timeout_ms) == 1) {
    const ssize_t n = ::recv(fd, buffer, sizeof buffer, 0);
    if (n <= 0) {
      *closed = n == 0;
      break;
    }
    all.insert(all.end(), buffer, buffer + n);
  }
  return all;
}

TEST(Server, AfterTheLastWrongCodeNothingMoreIsReadAndTheAddressWaits) {
  ServerOptions o = localOptions();
  o.max_pairing_attempts = 2;
  Server server(o);
  // Guesses sent in one go by a client that never reads: the right code after the limit must not pair.
  const int fd = rawConnect(server.port());
  ASSERT_GE(fd, 0);
  Bytes guesses;
  for (const char* text : {"pair 1111", "pair 2222", "pair 4711", "next"}) {
    const Bytes one = encodeStringMessage(kCommandName, text, 0);
    guesses.insert(guesses.end(), one.begin(), one.end());
  }
  ASSERT_EQ(::send(fd, guesses.data(), guesses.size(), 0), static_cast<ssize_t>(guesses.size()));
  bool closed = false;
  const Bytes got = readUntilClosed(fd, 3000, &closed);
  EXPECT_TRUE(closed);
  const std::string text(got.begin(), got.end());
  EXPECT_EQ(text.find("paired: commands accepted"), std::string::npos);
  EXPECT_TRUE(server.takeCommands().empty());
  ::close(fd);
  // The same address is refused on reconnect, with the reason.
  HeadsetClient again;
  ASSERT_FALSE(again.connect("127.0.0.1", server.port()));
  const std::string refusal = waitReply(again, "connect");
  EXPECT_THAT(refusal, HasSubstr("\"accepted\":false"));
  EXPECT_THAT(refusal, HasSubstr("too many wrong pairing codes"));
  EXPECT_GE(server.stats().clients_refused, 1u);
}

TEST(Server, AClientSendingOnlyMalformedMessagesIsDisconnected) {
  ServerOptions o = localOptions();
  o.max_rejected_messages = 5;
  Server server(o);
  const int fd = rawConnect(server.port());
  ASSERT_GE(fd, 0);
  Bytes bad;
  for (int i = 0; i < 50; ++i) {
    Bytes one = encodeStringMessage(kCommandName, "next", 0);
    one.back() ^= 1;  // bad CRC
    bad.insert(bad.end(), one.begin(), one.end());
  }
  ASSERT_EQ(::send(fd, bad.data(), bad.size(), 0), static_cast<ssize_t>(bad.size()));
  bool closed = false;
  readUntilClosed(fd, 3000, &closed);
  EXPECT_TRUE(closed);
  EXPECT_EQ(server.stats().messages_rejected, 5u);  // the rest was never looked at
  ::close(fd);
}

TEST(Server, ASlowReaderGetsRecentUpdatesNotABacklog) {
  ServerOptions o = localOptions();
  o.femur_model = {};
  o.arrow_model = {};
  o.stall_timeout_s = 600;  // not dropped however long a loaded machine takes to publish
  Server server(o);
  const int fd = rawConnect(server.port(), 4096);  // a headset that does not read for a while
  ASSERT_GE(fd, 0);
  ASSERT_TRUE(waitFor([&] { return server.clients().size() == 1; }));
  constexpr int kUpdates = 600;
  for (int i = 1; i <= kUpdates; ++i) {
    server.publish(update(i));
    std::this_thread::sleep_for(std::chrono::microseconds(1500));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  // Now it reads everything: what the kernels held, then the latest.
  MessageReader reader(ReaderLimits{.max_body_bytes = 1 << 20, .max_string_bytes = 1 << 16});
  std::vector<std::uint64_t> sequences;
  std::uint8_t buffer[4096];
  pollfd p{fd, POLLIN, 0};
  // Until the newest arrives (or nothing comes for half a minute: a failure).
  while ((sequences.empty() || sequences.back() != static_cast<std::uint64_t>(kUpdates)) && ::poll(&p, 1, 30000) == 1) {
    const ssize_t n = ::recv(fd, buffer, sizeof buffer, 0);
    if (n <= 0) break;
    reader.feed(buffer, static_cast<std::size_t>(n));
    for (ReadResult r = reader.next(); r.status == ReadStatus::message; r = reader.next())
      if (r.message.device_name == kStateName && r.message.text)
        if (const auto s = parseStateJson(*r.message.text)) sequences.push_back(s->sequence);
  }
  const std::vector<ClientInfo> infos = server.clients();
  ::close(fd);
  ASSERT_EQ(infos.size(), 1u);
  EXPECT_GT(infos[0].updates_skipped, 0u);
  ASSERT_FALSE(sequences.empty());
  EXPECT_EQ(sequences.back(), static_cast<std::uint64_t>(kUpdates));  // the newest arrives
  EXPECT_TRUE(std::is_sorted(sequences.begin(), sequences.end()));
  // What was waiting when it started to read is small: a few kernel buffers' worth, not hundreds of updates.
  EXPECT_LT(sequences.size(), 80u) << "first " << sequences.front();
}

TEST(Server, AnAcceptErrorSuchAsEmfileBacksOffInsteadOfSpinning) {
  Server server(localOptions());
  rlimit old{};
  ASSERT_EQ(getrlimit(RLIMIT_NOFILE, &old), 0);
  // Use every descriptor but one, for the connecting socket: the server's accept then fails with EMFILE.
  std::vector<int> filler;
  // The limit just above the descriptors open now (the lowest free one tells), so there is always some to fill.
  const int first_free = ::dup(0);
  ASSERT_GE(first_free, 0);
  ::close(first_free);
  rlimit low = old;
  low.rlim_cur = static_cast<rlim_t>(first_free) + 32;
  ASSERT_EQ(setrlimit(RLIMIT_NOFILE, &low), 0);
  for (int fd; (fd = ::dup(0)) >= 0;) filler.push_back(fd);
  if (filler.empty()) {
    setrlimit(RLIMIT_NOFILE, &old);
    FAIL() << "no descriptor could be opened below the lowered limit";
  }
  ::close(filler.back());
  filler.pop_back();
  const int fd = rawConnect(server.port());
  rusage before{}, after{};
  getrusage(RUSAGE_SELF, &before);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  getrusage(RUSAGE_SELF, &after);
  const auto cpu_ms = [](const rusage& r) {
    return static_cast<double>(r.ru_utime.tv_sec + r.ru_stime.tv_sec) * 1000.0 +
           static_cast<double>(r.ru_utime.tv_usec + r.ru_stime.tv_usec) / 1000.0;
  };
  const double busy_ms = cpu_ms(after) - cpu_ms(before);
  const std::size_t clients_while_full = server.clients().size();
  for (int f : filler) ::close(f);
  setrlimit(RLIMIT_NOFILE, &old);
  ASSERT_GE(fd, 0);
  EXPECT_EQ(clients_while_full, 0u);
  EXPECT_LT(busy_ms, 100.0);  // a retry loop on EMFILE would burn the whole 300 ms
  // Once descriptors are free again the waiting connection is accepted.
  EXPECT_TRUE(waitFor([&] { return server.clients().size() == 1; }));
  ::close(fd);
}

TEST(Server, MalformedInputIsRejectedAndTheServerCarriesOn) {
  Server server(localOptions());
  HeadsetClient bad;
  ASSERT_FALSE(bad.connect("127.0.0.1", server.port()));
  // A raw socket: a message with a bad CRC, then one claiming a 1 GB body.
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(server.port()));
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  Bytes crc = encodeStringMessage(kCommandName, "next", 0);
  crc.back() ^= 1;
  ASSERT_EQ(::send(fd, crc.data(), crc.size(), 0), static_cast<ssize_t>(crc.size()));
  ASSERT_TRUE(waitFor([&] { return server.stats().messages_rejected == 1; }));
  Bytes huge = encodeStringMessage(kCommandName, "next", 0);
  huge[42 + 4] = 0x40;  // body size 0x40000000 + 4
  ASSERT_EQ(::send(fd, huge.data(), kIgtlHeaderBytes, 0), static_cast<ssize_t>(kIgtlHeaderBytes));
  ASSERT_TRUE(waitFor([&] { return server.stats().messages_rejected == 2; }));
  // The server closed that connection: reads end with 0 after whatever it had queued.
  char buffer[65536];
  ssize_t n = 0;
  pollfd p{fd, POLLIN, 0};
  while (::poll(&p, 1, 3000) == 1 && (n = ::recv(fd, buffer, sizeof buffer, 0)) > 0) {
  }
  EXPECT_EQ(n, 0);
  ::close(fd);
  // Others are still served.
  server.publish(update(1));
  const std::optional<HeadsetUpdate> u = bad.receiveUpdate(3);
  ASSERT_TRUE(u) << bad.lastError();
  EXPECT_EQ(u->state.sequence, 1u);
}

TEST(Server, AFloodingClientDoesNotStarveTheOthers) {
  Server server(localOptions());
  HeadsetClient healthy;
  ASSERT_FALSE(healthy.connect("127.0.0.1", server.port()));
  // Unpaired commands as fast as the socket takes them (their replies are capped, never read), until told to stop.
  std::atomic<bool> stop{false};
  std::thread flood([&] {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(server.port()));
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) return;
    Bytes many;
    for (int i = 0; i < 1000; ++i) {
      const Bytes one = encodeStringMessage(kCommandName, "status", 0);
      many.insert(many.end(), one.begin(), one.end());
    }
    while (!stop)
      if (::send(fd, many.data(), many.size(), MSG_NOSIGNAL) <= 0) break;
    ::close(fd);
  });
  ASSERT_TRUE(waitFor([&] { return server.stats().commands_refused > 1000; }));  // the flood is under way
  const std::uint64_t refused_before = server.stats().commands_refused;
  int received = 0;
  for (int i = 1; i <= 30; ++i) {
    server.publish(update(i));
    if (std::optional<HeadsetUpdate> u = healthy.receiveUpdate(30); u && u->state.sequence == static_cast<std::uint64_t>(i))
      ++received;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const std::uint64_t refused_while_publishing = server.stats().commands_refused;
  stop = true;
  flood.join();
  EXPECT_EQ(received, 30);  // each update arrived, in order, while the flood went on
  EXPECT_GT(refused_while_publishing, refused_before);
}

TEST(Server, AddressesNotOnTheAllowListAreRefused) {
  ServerOptions o = localOptions();
  o.allow = {"10.11.12.13"};
  Server server(o);
  HeadsetClient c;
  ASSERT_FALSE(c.connect("127.0.0.1", server.port()));
  std::optional<IgtlMessage> m = c.receive(3);
  ASSERT_TRUE(m);
  EXPECT_THAT(*m->text, HasSubstr("not on the allow-list"));
  EXPECT_FALSE(c.receive(3));
  EXPECT_FALSE(c.connected());
  EXPECT_EQ(server.stats().clients_refused, 1u);
  EXPECT_EQ(server.stats().clients_accepted, 0u);
}

TEST(Server, TheClientBoundIsKept) {
  ServerOptions o = localOptions();
  o.max_clients = 1;
  Server server(o);
  HeadsetClient first, second;
  ASSERT_FALSE(first.connect("127.0.0.1", server.port()));
  ASSERT_TRUE(waitFor([&] { return server.clients().size() == 1; }));
  ASSERT_FALSE(second.connect("127.0.0.1", server.port()));
  const std::optional<IgtlMessage> m = second.receive(3);
  ASSERT_TRUE(m);
  EXPECT_THAT(*m->text, HasSubstr("--max-clients"));
  EXPECT_TRUE(waitFor([&] { return server.stats().clients_refused == 1; }));
}

TEST(Server, AStalledClientIsSkippedThenDroppedWithoutDelayingTheOthers) {
  ServerOptions o = localOptions();
  o.femur_model = model::makeSphere(50.0, 300, 600);  // ~180k points: fills a stalled client's socket at once
  o.stall_timeout_s = 0.5;
  Server server(o);
  // The stalled client: a small receive buffer, never reads.
  const int stalled = ::socket(AF_INET, SOCK_STREAM, 0);
  const int small = 4096;
  setsockopt(stalled, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(server.port()));
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  ASSERT_EQ(::connect(stalled, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  HeadsetClient healthy;
  ASSERT_FALSE(healthy.connect("127.0.0.1", server.port()));
  ASSERT_TRUE(waitFor([&] { return server.clients().size() == 2; }));

  double worst_publish_ms = 0;
  std::vector<double> publish_ms;
  std::uint64_t received = 0, last = 0;
  for (int i = 1; i <= 60; ++i) {
    const TimePoint before = Clock::now();
    server.publish(update(i));
    publish_ms.push_back(toMilliseconds(Clock::now() - before));
    worst_publish_ms = std::max(worst_publish_ms, publish_ms.back());
    // The healthy client reads at the guidance rate.
    while (std::optional<HeadsetUpdate> u = healthy.receiveUpdate(30)) {
      ++received;
      last = u->state.sequence;
      if (last == static_cast<std::uint64_t>(i)) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(16));
  }
  // publish never waits for a socket: typically 0.1 ms, while a send blocked on the stalled socket would last until
  // the 0.5 s stall timeout or forever (the worst case on a loaded machine is streaming_bench's figure, not a test's).
  std::sort(publish_ms.begin(), publish_ms.end());
  EXPECT_LT(publish_ms[publish_ms.size() / 2], 1.0);
  RecordProperty("worst_publish_ms", std::to_string(worst_publish_ms));
  EXPECT_EQ(last, 60u);
  EXPECT_EQ(received, 60u);
  EXPECT_TRUE(waitFor([&] { return server.stats().clients_dropped == 1; }));
  ASSERT_EQ(server.clients().size(), 1u);
  EXPECT_EQ(server.clients()[0].updates_skipped, 0u);
  ::close(stalled);
}

TEST(Server, EachUpdateIsAlsoADatagram) {
  const int udp = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  ASSERT_EQ(::bind(udp, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  socklen_t len = sizeof a;
  getsockname(udp, reinterpret_cast<sockaddr*>(&a), &len);
  ServerOptions o = localOptions();
  o.udp_destinations = {"127.0.0.1:" + std::to_string(ntohs(a.sin_port))};
  Server server(o);
  server.publish(update(1));
  server.publish(update(2));
  for (std::uint64_t seq = 1; seq <= 2; ++seq) {
    std::uint8_t buffer[512];
    pollfd p{udp, POLLIN, 0};
    ASSERT_EQ(::poll(&p, 1, 3000), 1);
    const ssize_t n = ::recv(udp, buffer, sizeof buffer, 0);
    const DecodedDatagram d = decodeDatagram(buffer, static_cast<std::size_t>(n));
    ASSERT_TRUE(d.update) << d.error;
    EXPECT_EQ(d.update->sequence, seq);
    EXPECT_NEAR(*d.update->position_error_mm, 4.0 + static_cast<double>(seq), 1e-5);
    ASSERT_TRUE(d.update->anchor_from_drill);
    EXPECT_NEAR(d.update->anchor_from_drill->translation().z(), 100.0 + static_cast<double>(seq), 1e-4);
  }
  EXPECT_TRUE(waitFor([&] { return server.stats().datagrams_sent == 2; }));  // counted just after sendto returns
  ::close(udp);
}

TEST(ServerOptions, UnsafeOrBadSettingsAreRefused) {
  ServerOptions o = localOptions();
  o.bind_address = "0.0.0.0";
  EXPECT_THROW(
      {
        try {
          o.validate();
        } catch (const InvalidInput& e) {
          EXPECT_THAT(e.what(), HasSubstr("--allow"));
          throw;
        }
      },
      InvalidInput);
  o.allow = {"192.168.1.20"};
  EXPECT_NO_THROW(o.validate());
  o.allow = {"headset.local"};
  EXPECT_THROW(o.validate(), InvalidInput);
  o = localOptions();
  o.udp_destinations = {"127.0.0.1"};
  EXPECT_THROW(o.validate(), InvalidInput);
  o.udp_destinations = {"127.0.0.1:70000"};
  EXPECT_THROW(o.validate(), InvalidInput);
  o = localOptions();
  o.pairing_code = "a b";
  EXPECT_THROW(o.validate(), InvalidInput);
  o = localOptions();
  o.port = 1;  // privileged (or taken): a clear Error, not a crash
  if (::geteuid() != 0) {
    EXPECT_THROW(Server{o}, Error);
  }
}

}  // namespace
}  // namespace hipnav::streaming
