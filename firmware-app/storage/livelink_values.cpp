#include "firmware-app/storage/livelink_values.hpp"

#include <algorithm>
#include <string>

namespace facebox {
namespace {

constexpr std::array<std::string_view, 61> kLiveLinkNames = {
    "EyeBlinkLeft",
    "EyeLookDownLeft",
    "EyeLookInLeft",
    "EyeLookOutLeft",
    "EyeLookUpLeft",
    "EyeSquintLeft",
    "EyeWideLeft",
    "EyeBlinkRight",
    "EyeLookDownRight",
    "EyeLookInRight",
    "EyeLookOutRight",
    "EyeLookUpRight",
    "EyeSquintRight",
    "EyeWideRight",
    "JawForward",
    "JawLeft",
    "JawRight",
    "JawOpen",
    "MouthClose",
    "MouthFunnel",
    "MouthPucker",
    "MouthLeft",
    "MouthRight",
    "MouthSmileLeft",
    "MouthSmileRight",
    "MouthFrownLeft",
    "MouthFrownRight",
    "MouthDimpleLeft",
    "MouthDimpleRight",
    "MouthStretchLeft",
    "MouthStretchRight",
    "MouthRollLower",
    "MouthRollUpper",
    "MouthShrugLower",
    "MouthShrugUpper",
    "MouthPressLeft",
    "MouthPressRight",
    "MouthLowerDownLeft",
    "MouthLowerDownRight",
    "MouthUpperUpLeft",
    "MouthUpperUpRight",
    "BrowDownLeft",
    "BrowDownRight",
    "BrowInnerUp",
    "BrowOuterUpLeft",
    "BrowOuterUpRight",
    "CheekPuff",
    "CheekSquintLeft",
    "CheekSquintRight",
    "NoseSneerLeft",
    "NoseSneerRight",
    "TongueOut",
    "HeadYaw",
    "HeadPitch",
    "HeadRoll",
    "LeftEyeYaw",
    "LeftEyePitch",
    "LeftEyeRoll",
    "RightEyeYaw",
    "RightEyePitch",
    "RightEyeRoll",
};
constexpr int kLiveLinkShapes = 52;  // the blendshapes; then the 9 rotations
constexpr int kLeftEyeYaw = 55;       // LeftEyeYaw, LeftEyePitch, LeftEyeRoll
constexpr int kRightEyeYaw = 58;      // RightEyeYaw, ...

bool endsWith(std::string_view s, std::string_view suffix) {
    return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

bool equalsIgnoreCase(std::string_view a, std::string_view b) {
    auto lower = [](char c) { return (c >= 'A' && c <= 'Z') ? static_cast<char>(c + 32) : c; };
    return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(),
                                              [&](char x, char y) { return lower(x) == lower(y); });
}

int liveLinkIndex(std::string_view name) {
    for (int j = 0; j < kLiveLinkShapes; ++j) {
        if (equalsIgnoreCase(name, kLiveLinkNames[j])) return j;
    }
    return -1;
}

// The index of the same shape on the other side (EyeBlinkLeft <-> EyeBlinkRight), or j.
int mirroredIndex(int j) {
    const std::string_view name = kLiveLinkNames[j];
    std::string other;
    if (endsWith(name, "Left")) {
        other = std::string(name.substr(0, name.size() - 4)) + "Right";
    } else if (endsWith(name, "Right")) {
        other = std::string(name.substr(0, name.size() - 5)) + "Left";
    } else {
        return j;
    }
    const int k = liveLinkIndex(other);
    return k >= 0 ? k : j;
}

}  // namespace

const std::array<std::string_view, kLiveLinkValueCount>& liveLinkValueNames() {
    return kLiveLinkNames;
}

LiveLinkValues::LiveLinkValues(const Layout& layout, bool mirror) : mirror_(mirror) {
    // Shapes the list lacks (a custom "browUpCenter") are not sent; unsolved ones stay 0.
    // The eye channels are ARKit's names: they land in the eye slots like the others.
    for (const std::string& name : outputChannelNames(layout)) {
        int j = liveLinkIndex(name);
        if (j >= 0 && mirror) j = mirroredIndex(j);
        slots_.push_back(j);
    }
    // The eyes' yaw and pitch (roll stays 0), degrees / 180 as the app sends them.
    // Mirrored: the other eye's slots, and a yaw toward the actor's left becomes one toward
    // the character's right.
    for (const EyeDef& e : layout.eyes) {
        const bool left = (e.side == EyeSide::Left) != mirror;
        eye_slots_.push_back(left ? kLeftEyeYaw : kRightEyeYaw);
    }
}

void LiveLinkValues::fill(const FrameResult& frame,
                          std::array<float, kLiveLinkValueCount>& values) const {
    values.fill(0.0F);
    for (std::size_t i = 0; i < slots_.size(); ++i) {
        if (slots_[i] < 0) continue;
        const float w = channelValue(frame, i);
        // NaN fails the comparison and becomes 0.
        values[static_cast<std::size_t>(slots_[i])] = w >= 0.F ? std::min(w, 1.F) : 0.F;
    }
    constexpr float kToHalfTurns = 1.0F / 3.14159265F;  // radians -> degrees / 180
    for (std::size_t e = 0; e < eye_slots_.size(); ++e) {
        if (2 * e + 1 >= frame.eye_angles.size()) break;
        const float yaw = frame.eye_angles[2 * e] * kToHalfTurns;
        const float pitch = frame.eye_angles[2 * e + 1] * kToHalfTurns;
        const auto at = static_cast<std::size_t>(eye_slots_[e]);
        values[at] = std::clamp(mirror_ ? -yaw : yaw, -1.0F, 1.0F);
        values[at + 1] = std::clamp(pitch, -1.0F, 1.0F);
    }
}

}  // namespace facebox
