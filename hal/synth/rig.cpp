// Loading and deforming the Face Cap rig, its recorded performance, and the dot set (rig.hpp).
// Face Cap by Bannaflak (https://www.bannaflak.com/face-cap).
#include "hal/synth/rig.hpp"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "pipeline/error.hpp"

namespace facebox::synth {
namespace {

static_assert(std::endian::native == std::endian::little, "rig.bin is little endian");

std::string readAll(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw Error(path + ": cannot open");
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

int positiveCount(const nlohmann::json& j, const char* key, const std::string& path) {
    if (!j.contains(key) || !j.at(key).is_number_integer() || j.at(key).get<long long>() <= 0 ||
        j.at(key).get<long long>() > 100'000'000) {
        throw Error(path + ": \"" + key + "\" must be a positive whole number");
    }
    return j.at(key).get<int>();
}

// The dots, chosen on the neutral mesh as the front-most vertex nearest each default-layout
// position (scripted once, then fixed here so that the set never shifts): brows, forehead and
// nose bridge (rigid), cheeks, nasolabial folds, mouth corners, lips, chin and jaw line. No dot
// on the eyelids (they blink). The lip dots sit near the vermilion border of the upper lip and
// on the middle of the lower lip's red, and chin_top in the mentolabial crease: lower on the
// lip, a dot turns under the lip curl when the jaw opens with the lips funnelled (the recorded
// performance does this), higher inside it, rolled lips hide it.
// clang-format off
constexpr RigDot kDots[] = {
    {"forehead_r", 813, false},  {"forehead_c", 769, true},     {"forehead_l", 818, false},
    {"brow_r_3", 1037, false},   {"brow_r_2", 1035, false},     {"brow_r_1", 1033, false},
    {"brow_l_1", 1030, false},   {"brow_l_2", 1027, false},     {"brow_l_3", 849, false},
    {"nose_bridge", 1266, true}, {"nose_r", 1343, false},       {"nose_l", 1683, false},
    {"cheek_r_1", 1383, false},  {"cheek_l_1", 1795, false},    {"cheek_r_2", 1398, false},
    {"cheek_l_2", 1650, false},  {"cheek_r_3", 1509, false},    {"cheek_l_3", 1114, false},
    {"nlf_r_1", 1585, false},    {"nlf_l_1", 1635, false},      {"nlf_r_2", 1524, false},
    {"nlf_l_2", 1556, false},    {"mouth_corner_r", 1444, false}, {"mouth_corner_l", 1553, false},
    {"lip_u_r", 1458, false},    {"lip_u_c", 1530, false},      {"lip_u_l", 1532, false},
    {"lip_d_r", 958, false},     {"lip_d_c", 960, false},       {"lip_d_l", 1101, false},
    {"chin_top", 589, false},    {"chin_r", 581, false},        {"chin_c", 601, false},
    {"chin_l", 578, false},      {"jaw_r_1", 1079, false},      {"jaw_r_2", 924, false},
    {"jaw_r_3", 598, false},     {"jaw_l_1", 1645, false},      {"jaw_l_2", 729, false},
    {"jaw_l_3", 611, false},
};
// clang-format on

}  // namespace

std::span<const RigDot> rigDots() {
    return kDots;
}

std::string arkitName(std::string_view n) {
    std::string s(n);
    if (s.size() > 2 && s.compare(s.size() - 2, 2, "_L") == 0)
        return s.substr(0, s.size() - 2) + "Left";
    if (s.size() > 2 && s.compare(s.size() - 2, 2, "_R") == 0)
        return s.substr(0, s.size() - 2) + "Right";
    return s;
}

Rig Rig::load(const std::string& dir) {
    const std::string json_path = dir + "/rig.json";
    const std::string bin_path = dir + "/rig.bin";
    nlohmann::json j;
    try {
        j = nlohmann::json::parse(readAll(json_path));
    } catch (const nlohmann::json::exception& e) {
        throw Error(json_path + ": not valid JSON: " + e.what());
    }
    const int nv = positiveCount(j, "vertices", json_path);
    const int nt = positiveCount(j, "targets", json_path);
    const int nf = positiveCount(j, "triangles", json_path);
    Rig rig;
    if (!j.contains("target_names") || !j.at("target_names").is_array() ||
        j.at("target_names").size() != static_cast<std::size_t>(nt)) {
        throw Error(json_path + ": \"target_names\" must list " + std::to_string(nt) + " names");
    }
    for (const auto& n : j.at("target_names")) {
        if (!n.is_string()) throw Error(json_path + ": \"target_names\" must hold strings");
        rig.names_.push_back(n.get<std::string>());
    }
    const std::string bin = readAll(bin_path);
    const std::size_t expected =
        static_cast<std::size_t>(nv) * 12 * (1 + static_cast<std::size_t>(nt)) +
        static_cast<std::size_t>(nf) * 12;
    if (bin.size() != expected) {
        throw Error(bin_path + ": " + std::to_string(bin.size()) + " bytes, but rig.json (" +
                    std::to_string(nv) + " vertices, " + std::to_string(nt) + " targets, " +
                    std::to_string(nf) + " triangles) needs " + std::to_string(expected));
    }
    const char* p = bin.data();
    auto readVec = [&p](std::vector<Eigen::Vector3f>& out, std::size_t n) {
        out.resize(n);
        for (Eigen::Vector3f& v : out) {
            float f[3];
            std::memcpy(f, p, sizeof f);
            p += sizeof f;
            v = {f[0], f[1], f[2]};
        }
    };
    readVec(rig.neutral_, static_cast<std::size_t>(nv));
    readVec(rig.deltas_, static_cast<std::size_t>(nv) * nt);
    rig.triangles_.resize(static_cast<std::size_t>(nf));
    for (Eigen::Vector3i& t : rig.triangles_) {
        std::uint32_t i[3];
        std::memcpy(i, p, sizeof i);
        p += sizeof i;
        for (int k = 0; k < 3; ++k) {
            if (i[k] >= static_cast<std::uint32_t>(nv)) {
                throw Error(bin_path + ": triangle index " + std::to_string(i[k]) +
                            " out of range (" + std::to_string(nv) + " vertices)");
            }
            t[k] = static_cast<int>(i[k]);
        }
    }
    for (const Eigen::Vector3f& v : rig.neutral_) {
        if (!v.allFinite()) throw Error(bin_path + ": a neutral vertex is not finite");
    }
    for (const RigDot& d : kDots) {
        if (d.vertex >= nv)
            throw Error(bin_path + ": too few vertices for the dot set (not the Face Cap rig?)");
    }
    return rig;
}

std::span<const Eigen::Vector3f> Rig::delta(int target) const {
    const std::size_t nv = neutral_.size();
    return {&deltas_[static_cast<std::size_t>(target) * nv], nv};
}

int Rig::targetIndex(std::string_view name) const {
    for (std::size_t k = 0; k < names_.size(); ++k) {
        if (names_[k] == name || arkitName(names_[k]) == name) return static_cast<int>(k);
    }
    return -1;
}

void Rig::deform(std::span<const float> weights, std::span<Eigen::Vector3f> out) const {
    std::copy(neutral_.begin(), neutral_.end(), out.begin());
    const std::size_t nv = neutral_.size();
    for (std::size_t k = 0; k < names_.size() && k < weights.size(); ++k) {
        const float w = weights[k];
        if (w == 0.0F) continue;
        const Eigen::Vector3f* d = &deltas_[k * nv];
        for (std::size_t v = 0; v < nv; ++v) out[v] += w * d[v];
    }
}

void Rig::normals(std::span<const Eigen::Vector3f> vertices, std::span<Eigen::Vector3f> out) const {
    std::fill(out.begin(), out.end(), Eigen::Vector3f::Zero());
    for (const Eigen::Vector3i& t : triangles_) {
        const Eigen::Vector3f n =
            (vertices[t[1]] - vertices[t[0]]).cross(vertices[t[2]] - vertices[t[0]]);
        for (int k = 0; k < 3; ++k) out[t[k]] += n;
    }
    for (Eigen::Vector3f& n : out) {
        const float len = n.norm();
        n = len > 0.0F ? Eigen::Vector3f(n / len) : Eigen::Vector3f(0.0F, 0.0F, 1.0F);
    }
}

RigPerformance RigPerformance::load(const std::string& path, const Rig& rig) {
    std::istringstream in(readAll(path));
    std::string line;
    if (!std::getline(in, line)) throw Error(path + ": empty");
    std::vector<int> columns;  // target per column after time_s
    {
        std::istringstream h(line);
        std::string cell;
        std::getline(h, cell, ',');
        if (cell != "time_s") throw Error(path + ":1: the first column must be time_s");
        while (std::getline(h, cell, ',')) {
            if (!cell.empty() && cell.back() == '\r') cell.pop_back();
            const int k = rig.targetIndex(cell);
            if (k < 0) throw Error(path + ":1: column \"" + cell + "\" is not a target of the rig");
            columns.push_back(k);
        }
    }
    RigPerformance perf;
    perf.targets_ = rig.targetCount();
    int row = 1;
    while (std::getline(in, line)) {
        ++row;
        if (line.empty() || line == "\r") continue;
        std::istringstream s(line);
        std::string cell;
        std::vector<float> w(static_cast<std::size_t>(perf.targets_), 0.0F);
        std::getline(s, cell, ',');
        char* end = nullptr;
        const double t = std::strtod(cell.c_str(), &end);
        if (end == cell.c_str() || !std::isfinite(t) ||
            (!perf.times_.empty() && t <= perf.times_.back())) {
            throw Error(path + ":" + std::to_string(row) + ": time_s must be a number, increasing");
        }
        std::size_t c = 0;
        while (std::getline(s, cell, ',')) {
            if (c >= columns.size())
                throw Error(path + ":" + std::to_string(row) + ": too many columns");
            const double v = std::strtod(cell.c_str(), &end);
            if (end == cell.c_str() || !std::isfinite(v)) {
                throw Error(path + ":" + std::to_string(row) + ": column " + std::to_string(c + 2) +
                            " is not a number");
            }
            w[static_cast<std::size_t>(columns[c++])] = static_cast<float>(std::clamp(v, 0.0, 1.0));
        }
        if (c != columns.size())
            throw Error(path + ":" + std::to_string(row) + ": too few columns");
        perf.times_.push_back(t);
        perf.weights_.insert(perf.weights_.end(), w.begin(), w.end());
    }
    if (perf.times_.size() < 2) throw Error(path + ": needs at least two rows");
    return perf;
}

void RigPerformance::sample(double t, std::span<float> out) const {
    const auto n = static_cast<std::size_t>(targets_);
    t = std::clamp(t, times_.front(), times_.back());
    const auto it = std::upper_bound(times_.begin(), times_.end(), t);
    const std::size_t hi =
        std::min(static_cast<std::size_t>(it - times_.begin()), times_.size() - 1);
    const std::size_t lo = hi == 0 ? 0 : hi - 1;
    const double span = times_[hi] - times_[lo];
    const float a = span > 0.0 ? static_cast<float>((t - times_[lo]) / span) : 0.0F;
    for (std::size_t k = 0; k < n; ++k) {
        out[k] = (1.0F - a) * weights_[lo * n + k] + a * weights_[hi * n + k];
    }
}

}  // namespace facebox::synth
