// The vmc and osc encoders against a real receiver: Debian's oscdump (liblo-tools) listening
// on a loopback UDP port, fed from a plain UDP socket the way the daemon's network loop sends.
// oscdump prints one line per message, bundles unpacked:
//   <timetag> /VMC/Ext/Blend/Val sf "jawOpen" 0.180000
// (floats with printf's %f: 6 decimals). Skipped when oscdump is not installed.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "firmware-app/net/udp_encoders.hpp"

extern char** environ;

namespace facebox::net {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

std::optional<std::string> findOnPath(const std::string& name) {
    const char* path = std::getenv("PATH");
    std::stringstream dirs(path != nullptr ? path : "/usr/bin:/bin");
    for (std::string dir; std::getline(dirs, dir, ':');) {
        std::string candidate = dir;
        candidate += "/";
        candidate += name;
        if (::access(candidate.c_str(), X_OK) == 0) return candidate;
    }
    return std::nullopt;
}

// A UDP port nobody listens on right now (the kernel's pick for an ephemeral bind), or 0.
int freeUdpPort() {
    const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (fd < 0) return 0;
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    const bool ok = ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
                    ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0;
    ::close(fd);
    return ok ? ntohs(a.sin_port) : 0;
}

// oscdump on a port, its stdout and stderr read through a pipe; stopped by the destructor.
class Oscdump {
  public:
    Oscdump(const std::string& binary, int port) : port_(port) {
        int fds[2];
        if (::pipe2(fds, O_CLOEXEC) != 0) return;
        posix_spawn_file_actions_t actions;
        posix_spawn_file_actions_init(&actions);
        posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
        posix_spawn_file_actions_adddup2(&actions, fds[1], STDERR_FILENO);
        // -L: line-buffered although stdout is a pipe.
        std::string a0 = binary, a1 = "-L", a2 = std::to_string(port);
        char* argv[] = {a0.data(), a1.data(), a2.data(), nullptr};
        if (posix_spawn(&pid_, binary.c_str(), &actions, nullptr, argv, environ) != 0) pid_ = -1;
        posix_spawn_file_actions_destroy(&actions);
        ::close(fds[1]);
        out_fd_ = fds[0];
        sock_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    }
    ~Oscdump() {
        if (pid_ > 0) {
            ::kill(pid_, SIGTERM);
            ::waitpid(pid_, nullptr, 0);
        }
        if (out_fd_ >= 0) ::close(out_fd_);
        if (sock_ >= 0) ::close(sock_);
    }
    Oscdump(const Oscdump&) = delete;
    Oscdump& operator=(const Oscdump&) = delete;

    [[nodiscard]] bool started() const { return pid_ > 0 && out_fd_ >= 0 && sock_ >= 0; }

    void send(const std::vector<std::uint8_t>& datagram) const {
        sockaddr_in to{};
        to.sin_family = AF_INET;
        to.sin_port = htons(static_cast<std::uint16_t>(port_));
        to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        ::sendto(sock_, datagram.data(), datagram.size(), 0, reinterpret_cast<sockaddr*>(&to),
                 sizeof to);
    }

    // Reads output until a line contains `needle` or `timeout` passes; returns all lines
    // received so far (and consumes them).
    std::vector<std::string> readUntil(const std::string& needle,
                                       std::chrono::milliseconds timeout) {
        const auto deadline = Clock::now() + timeout;
        while (buffer_.find(needle) == std::string::npos && Clock::now() < deadline) {
            pollfd p{out_fd_, POLLIN, 0};
            if (::poll(&p, 1, 50) <= 0) continue;
            char chunk[4096];
            const ssize_t n = ::read(out_fd_, chunk, sizeof chunk);
            if (n <= 0) break;  // oscdump exited
            buffer_.append(chunk, static_cast<std::size_t>(n));
        }
        std::vector<std::string> lines;
        std::stringstream s(buffer_);
        for (std::string line; std::getline(s, line);) lines.push_back(line);
        buffer_.clear();
        return lines;
    }

    // Sends a small message until oscdump prints it: the port is bound and it is reading.
    bool waitReady() {
        // "/probe" with no arguments, written out by hand: path, type tag ",", padded to 4.
        const std::vector<std::uint8_t> probe = {'/', 'p', 'r', 'o', 'b', 'e', 0, 0, ',', 0, 0, 0};
        for (int i = 0; i < 50; ++i) {
            send(probe);
            for (const std::string& line : readUntil("/probe", 100ms)) {
                if (line.find("/probe") != std::string::npos) return true;
            }
        }
        return false;
    }

  private:
    int port_;
    pid_t pid_ = -1;
    int out_fd_ = -1;
    int sock_ = -1;
    std::string buffer_;
};

struct Printed {
    std::string path;
    std::string types;
    std::vector<std::string> args;  // strings without their quotes
};

// "<sec>.<frac> /path types arg arg ..." (string arguments quoted, no spaces in ours).
std::vector<Printed> parseLines(const std::vector<std::string>& lines) {
    static const std::regex line_re(R"(^(?:[0-9a-f]{8}\.[0-9a-f]{8} )?(/\S*) ?(\S*) ?(.*)$)");
    std::vector<Printed> out;
    for (const std::string& line : lines) {
        std::smatch m;
        if (!std::regex_match(line, m, line_re)) continue;  // bundle markers, if any
        Printed p{m[1], m[2], {}};
        std::stringstream args(m[3]);
        for (std::string a; args >> a;) {
            if (a.size() >= 2 && a.front() == '"' && a.back() == '"') a = a.substr(1, a.size() - 2);
            p.args.push_back(a);
        }
        if (p.path != "/probe") out.push_back(std::move(p));
    }
    return out;
}

const std::vector<std::string> kShapes = {
    "eyeBlinkLeft",      "eyeLookDownLeft",    "eyeLookInLeft",
    "eyeLookOutLeft",    "eyeLookUpLeft",      "eyeSquintLeft",
    "eyeWideLeft",       "eyeBlinkRight",      "eyeLookDownRight",
    "eyeLookInRight",    "eyeLookOutRight",    "eyeLookUpRight",
    "eyeSquintRight",    "eyeWideRight",       "jawForward",
    "jawLeft",           "jawRight",           "jawOpen",
    "mouthClose",        "mouthFunnel",        "mouthPucker",
    "mouthLeft",         "mouthRight",         "mouthSmileLeft",
    "mouthSmileRight",   "mouthFrownLeft",     "mouthFrownRight",
    "mouthDimpleLeft",   "mouthDimpleRight",   "mouthStretchLeft",
    "mouthStretchRight", "mouthRollLower",     "mouthRollUpper",
    "mouthShrugLower",   "mouthShrugUpper",    "mouthPressLeft",
    "mouthPressRight",   "mouthLowerDownLeft", "mouthLowerDownRight",
    "mouthUpperUpLeft",  "mouthUpperUpRight",  "browDownLeft",
    "browDownRight",     "browInnerUp",        "browOuterUpLeft",
    "browOuterUpRight",  "cheekPuff",          "cheekSquintLeft",
    "cheekSquintRight",  "noseSneerLeft",      "noseSneerRight",
    "tongueOut",
};

class OscdumpTest : public ::testing::Test {
  protected:
    void SetUp() override {
        binary_ = findOnPath("oscdump");
        if (!binary_) {
            GTEST_SKIP() << "oscdump not installed (Debian package liblo-tools: "
                            "scripts/deps.sh --test)";
        }
        const int port = freeUdpPort();
        ASSERT_GT(port, 0) << "no free UDP port on 127.0.0.1";
        dump_.emplace(*binary_, port);
        ASSERT_TRUE(dump_->started());
        ASSERT_TRUE(dump_->waitReady()) << "oscdump printed nothing for a probe message";
        for (const std::string& n : kShapes) layout_.blendshapes.push_back({n, 0, {}});
        frame_.frame = 777;
        frame_.timestamp_ns = 1'000'000'000;
        for (std::size_t i = 0; i < kShapes.size(); ++i) {
            frame_.weights.push_back(0.015625F * static_cast<float>(i % 64));  // exact in %f
        }
        frame_.weights[3] = 1.7F;  // clamped to 1
    }

    std::optional<std::string> binary_;
    std::optional<Oscdump> dump_;
    Layout layout_;
    FrameResult frame_;
};

TEST_F(OscdumpTest, VmcFrameArrivesWithNamesValuesAndApplyLast) {
    OutputConfig o;
    o.type = OutputType::Vmc;
    o.names = NameStyle::Pascal;
    auto enc = makeFrameEncoder(o, layout_);
    std::vector<std::vector<std::uint8_t>> datagrams;
    enc->encode(frame_, 60.0, datagrams);
    ASSERT_GE(datagrams.size(), 2U);
    for (const auto& d : datagrams) dump_->send(d);

    const std::vector<Printed> msgs = parseLines(dump_->readUntil("/VMC/Ext/Blend/Apply", 5000ms));
    ASSERT_FALSE(msgs.empty()) << "oscdump printed nothing";
    EXPECT_EQ(msgs.back().path, "/VMC/Ext/Blend/Apply");
    std::map<std::string, double> values;
    bool ok_seen = false, t_seen = false;
    for (const Printed& m : msgs) {
        if (m.path == "/VMC/Ext/Blend/Val") {
            EXPECT_EQ(m.types, "sf");
            ASSERT_EQ(m.args.size(), 2U);
            values[m.args[0]] = std::stod(m.args[1]);
        } else if (m.path == "/VMC/Ext/OK") {
            ok_seen = true;
            EXPECT_EQ(m.types, "i");
            EXPECT_EQ(m.args, std::vector<std::string>{"1"});
        } else if (m.path == "/VMC/Ext/T") {
            t_seen = true;
            EXPECT_EQ(m.types, "f");
        } else {
            EXPECT_EQ(m.path, "/VMC/Ext/Blend/Apply");
        }
    }
    EXPECT_TRUE(ok_seen);
    EXPECT_TRUE(t_seen);
    ASSERT_EQ(values.size(), kShapes.size());
    for (std::size_t i = 0; i < kShapes.size(); ++i) {
        const std::string name = styledName(kShapes[i], NameStyle::Pascal);
        ASSERT_TRUE(values.contains(name)) << name;
        const double want = std::min(1.0, static_cast<double>(frame_.weights[i]));
        EXPECT_NEAR(values[name], want, 1e-6) << name;
    }
    EXPECT_NEAR(values["JawOpen"], 17 * 0.015625, 1e-6);
    EXPECT_EQ(values["EyeLookOutLeft"], 1.0);
}

TEST_F(OscdumpTest, OscFrameArrivesUnderPrefix) {
    OutputConfig o;
    o.type = OutputType::Osc;
    o.names = NameStyle::Underscore;
    o.prefix = "/face";
    auto enc = makeFrameEncoder(o, layout_);
    std::vector<std::vector<std::uint8_t>> datagrams;
    enc->encode(frame_, 60.0, datagrams);
    for (const auto& d : datagrams) dump_->send(d);

    const std::vector<Printed> msgs = parseLines(dump_->readUntil("/face/frame", 5000ms));
    ASSERT_EQ(msgs.size(), kShapes.size() + 1);
    for (std::size_t i = 0; i < kShapes.size(); ++i) {
        EXPECT_EQ(msgs[i].path, "/face/" + styledName(kShapes[i], NameStyle::Underscore));
        EXPECT_EQ(msgs[i].types, "f");
        ASSERT_EQ(msgs[i].args.size(), 1U);
        EXPECT_NEAR(std::stod(msgs[i].args[0]),
                    std::min(1.0, static_cast<double>(frame_.weights[i])), 1e-6);
    }
    EXPECT_EQ(msgs[17].path, "/face/jawOpen");
    EXPECT_EQ(msgs[0].path, "/face/eyeBlink_L");
    EXPECT_EQ(msgs.back().path, "/face/frame");
    EXPECT_EQ(msgs.back().types, "if");
    ASSERT_EQ(msgs.back().args.size(), 2U);
    EXPECT_EQ(msgs.back().args[0], "777");
}

}  // namespace
}  // namespace facebox::net
