// socketcand: stream framing, message parsing, and the hub with our client over real TCP
// on loopback (python-can as a peer is in test_socketcand_python_can.py).
#include "clutch_hil/protocol/socketcand.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <thread>

using namespace clutch_hil::protocol;
using namespace clutch_hil::protocol::socketcand;
using namespace std::chrono_literals;

TEST(SocketcandParser, SplitsAStreamIntoMessages) {
  StreamParser p;
  std::string garbage;
  p.feed("< hi >< ok ><fra");
  EXPECT_EQ(p.next(garbage), "hi");
  EXPECT_EQ(p.next(garbage), "ok");
  EXPECT_FALSE(p.next(garbage));
  EXPECT_TRUE(garbage.empty());
  p.feed("me 123 1.5 11 >");
  EXPECT_EQ(p.next(garbage), "frame 123 1.5 11");
}

TEST(SocketcandParser, ReportsGarbageAndRecovers) {
  StreamParser p;
  std::string garbage;
  p.feed("xyz < echo >");
  EXPECT_EQ(p.next(garbage), "echo");
  EXPECT_NE(garbage.find("outside"), std::string::npos);
  p.feed("< abc < ok >");
  EXPECT_EQ(p.next(garbage), "ok");
  EXPECT_FALSE(garbage.empty());
  p.feed(std::string(2000, 'A'));
  EXPECT_FALSE(p.next(garbage));
  EXPECT_FALSE(garbage.empty());
  EXPECT_EQ(p.buffered(), 0u);
  p.feed("<" + std::string(2000, 'A'));
  EXPECT_FALSE(p.next(garbage));
  EXPECT_NE(garbage.find("longer"), std::string::npos);
}

TEST(SocketcandMessages, SendAndFrameRoundTrip) {
  CanFrame f;
  f.id = 0x1AAAAAAA;
  f.extended = true;
  f.dlc = 2;
  f.data = {0x01, 0xF1};
  EXPECT_EQ(format_send(f), "< send 1AAAAAAA 2 01 F1 >");
  CanFrame g;
  std::string err;
  ASSERT_TRUE(parse_send("send 1AAAAAAA 2 1 F1", g, err)) << err;  // python-can's unpadded bytes
  EXPECT_EQ(g, f);
  int64_t ts = 0;
  ASSERT_TRUE(parse_frame("frame 123 23.424242 11223344", g, ts, err)) << err;
  EXPECT_EQ(g.id, 0x123u);
  EXPECT_EQ(g.dlc, 4);
  EXPECT_EQ(ts, 23'424'242'000);
  EXPECT_FALSE(parse_send("send 123 3 11 22", g, err));
  EXPECT_NE(err.find("DLC 3"), std::string::npos);
  EXPECT_FALSE(parse_send("send 800 0", g, err));
  EXPECT_FALSE(parse_send("send XYZ 1 00", g, err));
  EXPECT_FALSE(parse_frame("frame 123 nope 11", g, ts, err));
  EXPECT_EQ(format_frame(f, 1'500'000'000), "< frame 1AAAAAAA 1.500000 01F1 >");
}

TEST(SocketcandUrl, ParsesAndRejectsClearly) {
  auto u = parse_url("socketcand://127.0.0.1:29600/vcan0");
  EXPECT_EQ(u.host, "127.0.0.1");
  EXPECT_EQ(u.port, 29600);
  EXPECT_EQ(u.bus, "vcan0");
  EXPECT_EQ(parse_url("socketcand://localhost/can0").port, kDefaultPort);
  EXPECT_THROW(parse_url("tcp://x/y"), TransportError);
  EXPECT_THROW(parse_url("socketcand://host:99999/vcan0"), TransportError);
  EXPECT_THROW(parse_url("socketcand://host:1"), TransportError);
}

class HubTest : public ::testing::Test {
 protected:
  void SetUp() override {
    hub_ = std::make_unique<Hub>("127.0.0.1", 0);
    thread_ = std::thread([this] { hub_->run(stop_); });
  }
  void TearDown() override {
    stop_ = true;
    thread_.join();
  }
  Url url(const std::string& bus = "vcan0") { return Url{"127.0.0.1", hub_->port(), bus}; }
  std::unique_ptr<Hub> hub_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

TEST_F(HubTest, FramesGoToEveryOtherClientOfTheSameBus) {
  Client a(url()), b(url()), c(url()), other(url("vcan1"));
  std::this_thread::sleep_for(80ms);  // past the hub's hold-off for new raw clients
  CanFrame f;
  f.id = 0x110;
  f.dlc = 8;
  f.data = {1, 2, 3, 4, 5, 6, 7, 8};
  ASSERT_EQ(a.send(f), IoStatus::kOk);
  TimedFrame got;
  ASSERT_EQ(b.receive(got, 2s), IoStatus::kOk);
  EXPECT_EQ(got.frame, f);
  ASSERT_EQ(c.receive(got, 2s), IoStatus::kOk);
  EXPECT_EQ(got.frame, f);
  EXPECT_EQ(a.receive(got, 100ms), IoStatus::kTimeout);
  EXPECT_EQ(other.receive(got, 100ms), IoStatus::kTimeout);
  EXPECT_EQ(b.channel(), "vcan0");
}

TEST_F(HubTest, GarbageGetsAnErrorAndTheHubGoesOn) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(hub_->port());
  ::inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  const std::string junk = "\x01\x02 hello there < frobnicate > < send 123 9 00 >";
  ASSERT_GT(::send(fd, junk.data(), junk.size(), 0), 0);
  std::string reply;
  char buf[512];
  for (int i = 0; i < 20 && reply.find("frobnicate") == std::string::npos; ++i) {
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    reply.append(buf, static_cast<size_t>(n));
  }
  EXPECT_NE(reply.find("< hi >"), std::string::npos);
  EXPECT_NE(reply.find("< error garbage"), std::string::npos);
  EXPECT_NE(reply.find("unknown command 'frobnicate'"), std::string::npos);
  // A flood of garbage closes that connection, and only that one.
  const std::string flood(64 * 1024, 'Z');
  ::send(fd, flood.data(), flood.size(), MSG_NOSIGNAL);
  ::close(fd);
  Client x(url()), y(url());
  std::this_thread::sleep_for(80ms);
  CanFrame f;
  f.id = 0x7FF;
  f.dlc = 1;
  ASSERT_EQ(x.send(f), IoStatus::kOk);
  TimedFrame got;
  EXPECT_EQ(y.receive(got, 2s), IoStatus::kOk);
  EXPECT_GE(hub_->stats().protocol_errors, 2u);
}

TEST(SocketcandClient, UnreachableServerIsAClearError) {
  try {
    Client c(Url{"127.0.0.1", 1, "vcan0"});
    FAIL() << "connected to port 1?";
  } catch (const TransportError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot connect to 127.0.0.1:1"), std::string::npos) << e.what();
  }
}

TEST(OpenTransport, RejectsUnknownSpecsAndMissingInterfaces) {
  EXPECT_THROW(open_transport(""), TransportError);
  EXPECT_THROW(open_transport("http://x/y"), TransportError);
  try {
    open_transport("nosuchcan7");
    FAIL();
  } catch (const TransportError& e) {
    // Either this kernel has no CAN at all, or the interface does not exist: both named.
    const std::string w = e.what();
    EXPECT_TRUE(w.find("no CAN support") != std::string::npos || w.find("'nosuchcan7' does not exist") != std::string::npos) << w;
  }
}
