#include "firmware-app/storage/livelink_csv.hpp"

namespace facebox {

std::string liveLinkCsvName(const std::string& slate, int take, const std::string& subject) {
    const auto clean = [](const std::string& s) {
        std::string out;
        for (char c : s) {
            const auto u = static_cast<unsigned char>(c);
            out += (u < ' ' || c == '/' || c == '\\' || c == ':' || u == 127) ? '_' : c;
        }
        return out.empty() ? std::string("_") : out.substr(0, 64);
    };
    return clean(slate) + "_" + std::to_string(take) + "_" + clean(subject) + ".csv";
}

std::vector<std::string> liveLinkCsvColumns() {
    std::vector<std::string> columns{"Timecode", "BlendShapeCount"};
    for (std::string_view name : liveLinkValueNames()) columns.emplace_back(name);
    return columns;
}

LiveLinkCsvWriter::LiveLinkCsvWriter(const std::string& path, const Layout& layout)
    : csv_(path, false), map_(layout, false) {
    csv_.header(liveLinkCsvColumns());
}

void LiveLinkCsvWriter::add(const FrameResult& frame) {
    map_.fill(frame, values_);
    csv_.liveLinkRow(frame.timecode, values_);
}

}  // namespace facebox
