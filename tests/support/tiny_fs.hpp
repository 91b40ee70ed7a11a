// A small tmpfs mounted over a test folder, so a test can fill a disk for real (ENOSPC, EROFS)
// without touching the machine's disks. The mount lives in a private mount namespace of the test
// process: as root by unshare(CLONE_NEWNS), otherwise in a user namespace (unprivileged, where
// the kernel allows it). Both need a single-threaded process: ctest runs every GoogleTest case
// in a process of its own, so call it first in the test. Nothing to unmount: the namespace goes
// with the process.
#pragma once

#include <fcntl.h>
#include <sched.h>
#include <sys/mount.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <string>
#include <utility>

namespace facebox::testing {

// Mounts a tmpfs of `size_kb` over `dir` (created if missing), read-only when asked. Returns
// "" on success, else why it is not possible here (the test should skip with that reason).
inline std::string mountTinyTmpfs(const std::string& dir, long size_kb, bool read_only = false) {
    ::mkdir(dir.c_str(), 0755);
    const uid_t uid = ::getuid();
    const gid_t gid = ::getgid();
    if (::unshare(CLONE_NEWNS) != 0) {
        if (::unshare(CLONE_NEWUSER | CLONE_NEWNS) != 0) {
            return std::string("no private mount namespace: ") + std::strerror(errno);
        }
        std::ofstream("/proc/self/setgroups") << "deny";
        std::ofstream("/proc/self/uid_map") << "0 " << uid << " 1";
        std::ofstream("/proc/self/gid_map") << "0 " << gid << " 1";
    }
    // Mounts made here must not leak back into the parent namespace.
    if (::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0) {
        return std::string("cannot make / private: ") + std::strerror(errno);
    }
    const std::string options = "size=" + std::to_string(size_kb) + "k,mode=0777";
    const unsigned long flags = read_only ? static_cast<unsigned long>(MS_RDONLY) : 0UL;
    if (::mount("tmpfs", dir.c_str(), "tmpfs", flags, options.c_str()) != 0) {
        return std::string("cannot mount a tmpfs: ") + std::strerror(errno);
    }
    return "";
}

// RAII form: mounted by the constructor (error() says why not), unmounted by the destructor,
// so the TempDir around it can be removed afterwards.
class TinyTmpfs {
  public:
    TinyTmpfs(std::string dir, long size_kb, bool read_only = false)
        : dir_(std::move(dir)), error_(mountTinyTmpfs(dir_, size_kb, read_only)) {}
    ~TinyTmpfs() {
        if (error_.empty()) ::umount2(dir_.c_str(), MNT_DETACH);
    }
    TinyTmpfs(const TinyTmpfs&) = delete;
    TinyTmpfs& operator=(const TinyTmpfs&) = delete;
    [[nodiscard]] const std::string& error() const { return error_; }
    [[nodiscard]] const std::string& dir() const { return dir_; }
    // Grows (or shrinks) the file system, as an operator freeing space would.
    bool resize(long size_kb) {
        const std::string options = "size=" + std::to_string(size_kb) + "k";
        return ::mount("tmpfs", dir_.c_str(), "tmpfs", MS_REMOUNT, options.c_str()) == 0;
    }

  private:
    std::string dir_;
    std::string error_;
};

// Fills the file system of `dir` with a file `name` until about `leave_kb` are free.
inline void fillUntil(const std::string& dir, long leave_kb, const std::string& name = "filler") {
    struct ::statvfs st {};
    if (::statvfs(dir.c_str(), &st) != 0) return;
    long long todo = static_cast<long long>(st.f_bavail * st.f_frsize) - leave_kb * 1024LL;
    const std::string path = dir + "/" + name;
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    if (fd < 0) return;
    static char block[4096];
    while (todo > 0) {
        const ssize_t n = ::write(fd, block, static_cast<std::size_t>(std::min<long long>(todo, sizeof block)));
        if (n <= 0) break;
        todo -= n;
    }
    ::close(fd);
}

}  // namespace facebox::testing
