// CSV writers for weights and markers.
#include "firmware-app/storage/csv.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <unistd.h>

#include "firmware-app/storage/io_error.hpp"

namespace facebox {

std::vector<std::string> weightColumns(const Layout& layout, bool with_timecode) {
    std::vector<std::string> c{"frame", "time_s"};
    for (const std::string& name : outputChannelNames(layout)) c.push_back(name);
    for (const EyeDef& e : layout.eyes) {
        for (int a = 0; a < kEyeAnglesPerEye; ++a) c.push_back(eyeAngleName(e.side, a));
    }
    if (with_timecode) c.emplace_back("timecode");
    return c;
}

std::vector<std::string> markerColumns(const Layout& layout, bool with_timecode) {
    std::vector<std::string> c{"frame", "time_s"};
    for (const MarkerDef& m : layout.markers) {
        c.push_back(m.name + "_x");
        c.push_back(m.name + "_y");
    }
    if (with_timecode) c.emplace_back("timecode");
    return c;
}

CsvWriter::CsvWriter(std::string path, bool atomic)
    : path_(std::move(path)), write_path_(atomic ? path_ + ".partial" : path_), atomic_(atomic) {
    file_ = std::fopen(write_path_.c_str(), "wb");
    if (file_ == nullptr) {
        throw IoError(path_ + ": cannot write", errno);
    }
    line_.resize(4096);
}

CsvWriter::~CsvWriter() {
    if (file_ == nullptr) return;
    std::fclose(file_);
    if (atomic_) std::remove(write_path_.c_str());
}

void CsvWriter::append(const char* s, std::size_t n) {
    if (len_ + n > line_.size()) line_.resize(2 * (len_ + n));  // grows during the header only
    std::memcpy(line_.data() + len_, s, n);
    len_ += n;
}

void CsvWriter::appendNumber(double v, int decimals) {
    char buf[48];
    const int n = std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
    append(buf, static_cast<std::size_t>(n));
}

void CsvWriter::endRow() {
    append("\n", 1);
    if (std::fwrite(line_.data(), 1, len_, file_) != len_) {
        throw IoError(path_ + ": write failed", errno);
    }
    len_ = 0;
}

void CsvWriter::header(std::span<const std::string> columns) {
    for (std::size_t i = 0; i < columns.size(); ++i) {
        if (i > 0) append(",", 1);
        append(columns[i].data(), columns[i].size());
    }
    endRow();
}

void CsvWriter::begin(std::uint64_t frame, double time_s) {
    char buf[48];
    const int n = std::snprintf(buf, sizeof buf, "%llu,%.6f",
                                static_cast<unsigned long long>(frame), time_s);
    append(buf, static_cast<std::size_t>(n));
}

void CsvWriter::weightsRow(std::uint64_t frame, double time_s, std::span<const float> weights) {
    begin(frame, time_s);
    for (float w : weights) {
        append(",", 1);
        appendNumber(w, 5);
    }
    endRow();
}

void CsvWriter::weightsRow(std::uint64_t frame, double time_s, const FrameResult& result) {
    begin(frame, time_s);
    for (const auto* values : {&result.weights, &result.eye_weights}) {
        for (float w : *values) {
            append(",", 1);
            appendNumber(w, 5);
        }
    }
    for (float a : result.eye_angles) {
        append(",", 1);
        appendNumber(a, 5);
    }
    if (timecode_column_) {
        append(",", 1);
        appendTimecode(result.timecode);
    }
    endRow();
}

void CsvWriter::markersRow(std::uint64_t frame, double time_s, const FrameResult& result) {
    begin(frame, time_s);
    for (const MarkerObservation& m : result.markers) {
        append(",", 1);
        appendNumber(m.pos.x, 3);
        append(",", 1);
        appendNumber(m.pos.y, 3);
    }
    if (timecode_column_) {
        append(",", 1);
        appendTimecode(result.timecode);
    }
    endRow();
}

void CsvWriter::appendTimecode(const Timecode& tc) {
    char buf[40];
    const int n = formatTimecodeMillis(tc, buf, sizeof buf);
    append(buf, static_cast<std::size_t>(n));
}

void CsvWriter::liveLinkRow(const Timecode& tc, std::span<const float> values) {
    appendTimecode(tc);
    char buf[16];
    const int n = std::snprintf(buf, sizeof buf, ",%zu", values.size());
    append(buf, static_cast<std::size_t>(n));
    for (float v : values) {
        append(",", 1);
        appendNumber(v, 5);
    }
    endRow();
}

void CsvWriter::markersRow(std::uint64_t frame, double time_s,
                           std::span<const MarkerObservation> markers) {
    begin(frame, time_s);
    for (const MarkerObservation& m : markers) {
        append(",", 1);
        appendNumber(m.pos.x, 3);
        append(",", 1);
        appendNumber(m.pos.y, 3);
    }
    endRow();
}

void CsvWriter::flush() {
    if (file_ != nullptr && std::fflush(file_) != 0) {
        throw IoError(path_ + ": write failed", errno);
    }
}

void CsvWriter::sync() {
    flush();
    if (file_ != nullptr && ::fdatasync(fileno(file_)) != 0) {
        throw IoError(path_ + ": sync failed", errno);
    }
}

void CsvWriter::commit() {
    if (file_ == nullptr) return;
    flush();
    const bool synced = ::fsync(fileno(file_)) == 0;
    const bool closed = std::fclose(file_) == 0;
    file_ = nullptr;
    if (!synced || !closed) throw IoError(path_ + ": write failed", errno);
    if (atomic_ && std::rename(write_path_.c_str(), path_.c_str()) != 0) {
        throw IoError(path_ + ": cannot rename into place", errno);
    }
}

}  // namespace facebox
