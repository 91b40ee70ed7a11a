// Black-box tests of `facebox run` as systemd runs it: the sd_notify protocol (READY=1,
// WATCHDOG=1, STOPPING=1 on a real AF_UNIX datagram socket, the way systemd listens), SIGTERM
// closing a take within 2 s, and a take cut off by SIGKILL recovered at the next start.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "../support/run_command.hpp"

extern char** environ;

namespace facebox {
namespace {

using namespace std::chrono_literals;
using testing::TempDir;

// The shipped config with state in `dir` (the demo camera; no [gpio] chip exists here).
std::string writeConfig(const TempDir& dir) {
    std::ifstream in(std::string(FACEBOX_SOURCE_DIR) + "/config/facebox.toml");
    std::stringstream text;
    text << in.rdbuf();
    std::string config = text.str();
    config = std::regex_replace(config, std::regex("/var/lib/facebox/profiles"), dir / "profiles");
    config = std::regex_replace(config, std::regex("/var/lib/facebox/takes"), dir / "takes");
    // Any free port: tests run in parallel, and the box's 8080 may be taken on a dev machine.
    config = std::regex_replace(config, std::regex("listen = \"0\\.0\\.0\\.0:8080\""),
                                "listen = \"127.0.0.1:0\"");
    const std::string path = dir / "facebox.toml";
    std::ofstream(path) << config;
    return path;
}

// A facebox process with stdout/stderr in files; killed and reaped by the destructor.
class Daemon {
  public:
    Daemon(const std::vector<std::string>& args, const TempDir& dir,
           const std::vector<std::string>& extra_env = {})
        : err_(dir / "daemon.err") {
        std::vector<std::string> argv_s{FACEBOX_BIN};
        argv_s.insert(argv_s.end(), args.begin(), args.end());
        std::vector<char*> argv;
        for (std::string& a : argv_s) argv.push_back(a.data());
        argv.push_back(nullptr);
        std::vector<std::string> env_s;
        for (char** e = environ; *e != nullptr; ++e) {
            const std::string v = *e;
            if (v.rfind("NOTIFY_SOCKET=", 0) == 0 || v.rfind("WATCHDOG_", 0) == 0) continue;
            env_s.push_back(v);
        }
        env_s.insert(env_s.end(), extra_env.begin(), extra_env.end());
        std::vector<char*> envp;
        for (std::string& e : env_s) envp.push_back(e.data());
        envp.push_back(nullptr);
        posix_spawn_file_actions_t fa;
        posix_spawn_file_actions_init(&fa);
        const std::string out = dir / "daemon.out";
        posix_spawn_file_actions_addopen(&fa, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        posix_spawn_file_actions_addopen(&fa, 2, err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        const int rc = posix_spawn(&pid_, FACEBOX_BIN, &fa, nullptr, argv.data(), envp.data());
        posix_spawn_file_actions_destroy(&fa);
        if (rc != 0) pid_ = -1;
    }
    ~Daemon() {
        if (pid_ > 0 && !exited_) {
            ::kill(pid_, SIGKILL);
            waitpid(pid_, nullptr, 0);
        }
    }
    Daemon(const Daemon&) = delete;
    Daemon& operator=(const Daemon&) = delete;

    [[nodiscard]] int pid() const { return pid_; }
    void signal(int sig) const { ::kill(pid_, sig); }
    // Waits for the exit; false on timeout. `status` gets waitpid's status.
    bool waitExit(std::chrono::milliseconds timeout, int& status) {
        const auto end = std::chrono::steady_clock::now() + timeout;
        while (std::chrono::steady_clock::now() < end) {
            if (waitpid(pid_, &status, WNOHANG) == pid_) {
                exited_ = true;
                return true;
            }
            std::this_thread::sleep_for(10ms);
        }
        return false;
    }
    [[nodiscard]] std::string log() const { return testing::slurp(err_); }

  private:
    std::string err_;
    pid_t pid_ = -1;
    bool exited_ = false;
};

template <class F>
bool waitFor(F&& pred, std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
        if (pred()) return true;
        std::this_thread::sleep_for(20ms);
    }
    return pred();
}

int lines(const std::string& path) {
    std::ifstream in(path);
    std::string line;
    int n = 0;
    while (std::getline(in, line)) ++n;
    return n;
}

std::filesystem::path onlyTake(const std::string& root) {
    std::vector<std::filesystem::path> takes;
    if (std::filesystem::is_directory(root)) {
        for (const auto& e : std::filesystem::directory_iterator(root)) takes.push_back(e.path());
    }
    return takes.size() == 1 ? takes[0] : std::filesystem::path();
}

nlohmann::json sidecar(const std::filesystem::path& take) {
    std::ifstream in(take / "take.json");
    return nlohmann::json::parse(in, nullptr, false);
}

TEST(DaemonCli, TellsSystemdReadyPingsTheWatchdogAndSaysStopping) {
    TempDir dir("notify");
    const std::string config = writeConfig(dir);
    // systemd's side of sd_notify: a datagram socket the service writes its state to.
    const std::string socket_path = dir / "notify.sock";
    const int sock = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    ASSERT_GE(sock, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", socket_path.c_str());
    ASSERT_EQ(::bind(sock, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
    timeval tv{0, 200000};
    setsockopt(sock, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);

    Daemon d({"run", "--demo", "--config", config, "--quiet"}, dir,
             {"NOTIFY_SOCKET=" + socket_path, "WATCHDOG_USEC=600000"});
    ASSERT_GT(d.pid(), 0);
    bool ready = false;
    int watchdog = 0;
    bool status_line = false;
    const auto end = std::chrono::steady_clock::now() + 30s;
    while (std::chrono::steady_clock::now() < end && (!ready || watchdog < 3 || !status_line)) {
        char buf[4096];
        const ssize_t n = ::recv(sock, buf, sizeof buf - 1, 0);
        if (n <= 0) continue;
        const std::string msg(buf, static_cast<std::size_t>(n));
        ready = ready || msg.find("READY=1") != std::string::npos;
        if (msg.find("WATCHDOG=1") != std::string::npos) ++watchdog;
        status_line = status_line || msg.find("STATUS=tracking") != std::string::npos;
    }
    EXPECT_TRUE(ready) << d.log();
    EXPECT_GE(watchdog, 3) << "WATCHDOG=1 at least every WATCHDOG_USEC / 2";
    EXPECT_TRUE(status_line) << "STATUS= says what the box is doing";
    d.signal(SIGTERM);
    bool stopping = false;
    for (int i = 0; i < 20 && !stopping; ++i) {
        char buf[4096];
        const ssize_t n = ::recv(sock, buf, sizeof buf - 1, 0);
        if (n > 0)
            stopping = std::string(buf, static_cast<std::size_t>(n)).find("STOPPING=1") !=
                       std::string::npos;
    }
    EXPECT_TRUE(stopping);
    int status = 0;
    EXPECT_TRUE(d.waitExit(2s, status));
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << d.log();
    ::close(sock);
}

TEST(DaemonCli, SigtermStopsWithin2sAndClosesTheTake) {
    TempDir dir("sigterm_take");
    const std::string config = writeConfig(dir);
    Daemon d({"run", "--demo", "--config", config, "--quiet", "--record", "scene 1"}, dir);
    std::filesystem::path take;
    ASSERT_TRUE(waitFor(
        [&] {
            take = onlyTake(dir / "takes");
            return !take.empty() && lines(take / "weights.csv") > 30;
        },
        30s))
        << d.log();
    const auto t0 = std::chrono::steady_clock::now();
    d.signal(SIGTERM);
    int status = 0;
    ASSERT_TRUE(d.waitExit(2s, status)) << "still running 2 s after SIGTERM";
    EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << d.log();
    const nlohmann::json j = sidecar(take);
    EXPECT_EQ(j.value("state", ""), "complete");
    EXPECT_EQ(j.value("name", ""), "scene 1");
    EXPECT_NE(j.value("camera", ""), "") << "the take names its camera";
    EXPECT_EQ(j.value("frames", 0), lines(take / "weights.csv") - 1);
}

TEST(DaemonCli, ATakeCutOffBySigkillIsRecoveredAtTheNextStart) {
    TempDir dir("sigkill_take");
    const std::string config = writeConfig(dir);
    std::filesystem::path take;
    {
        Daemon d({"run", "--demo", "--config", config, "--quiet", "--record", "crash"}, dir);
        ASSERT_TRUE(waitFor(
            [&] {
                take = onlyTake(dir / "takes");
                return !take.empty() && lines(take / "weights.csv") > 45;
            },
            30s))
            << d.log();
        d.signal(SIGKILL);  // a crash, or a power cut as far as this process can tell
        int status = 0;
        ASSERT_TRUE(d.waitExit(2s, status));
        EXPECT_TRUE(WIFSIGNALED(status));
    }
    EXPECT_EQ(sidecar(take).value("state", ""), "recording") << "cut off, not closed";
    const int written = lines(take / "weights.csv");
    EXPECT_GT(written, 30) << "rows were synced as they came (every 0.5 s at most)";

    // The next start closes it: valid up to its last complete line, listed as recovered.
    Daemon again({"run", "--demo", "--config", config, "--quiet", "--frames", "3"}, dir);
    int status = 0;
    ASSERT_TRUE(again.waitExit(60s, status));
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << again.log();
    EXPECT_NE(again.log().find("was cut off"), std::string::npos) << again.log();
    const nlohmann::json j = sidecar(take);
    EXPECT_EQ(j.value("state", ""), "recovered");
    const int rows = lines(take / "weights.csv") - 1;
    EXPECT_EQ(j.value("frames", -1), rows);
    EXPECT_EQ(lines(take / "markers.csv") - 1, rows) << "both CSVs cut to the same frames";
    // Every remaining line is complete: as many fields as the header.
    std::ifstream in(take / "weights.csv");
    std::string header, line;
    std::getline(in, header);
    const auto fields = std::count(header.begin(), header.end(), ',');
    while (std::getline(in, line)) EXPECT_EQ(std::count(line.begin(), line.end(), ','), fields);
}

// `source = "demo"` is the demo as much as "demo:" is (the camera factory always said so): with
// no profile yet it calibrates itself from its own calibration segment, so weights move.
TEST(DaemonCli, DemoWithoutColonSelfCalibratesLikeDemoColon) {
    for (const std::string source : {"demo:", "demo"}) {
        TempDir dir(source == "demo" ? "demo_plain" : "demo_colon");
        const std::string config = writeConfig(dir);
        std::string text = testing::slurp(config);
        text = std::regex_replace(text, std::regex("\nsource = \"demo:\""),
                                  "\nsource = \"" + source + "\"");
        std::ofstream(config) << text;
        Daemon d({"run", "--config", config, "--quiet", "--frames", "3"}, dir);
        int status = 0;
        ASSERT_TRUE(d.waitExit(60s, status)) << source;
        EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << d.log();
        EXPECT_NE(d.log().find("calibrating from the demo's own calibration segment"),
                  std::string::npos)
            << "source = \"" << source << "\":\n"
            << d.log();
    }
}

}  // namespace
}  // namespace facebox
