// Name look-ups and region membership of a layout (see layout.hpp).
#include "pipeline/layout.hpp"

namespace facebox {
namespace {

template <typename Defs>
int indexByName(const Defs& defs, const std::string& name) {
    for (std::size_t i = 0; i < defs.size(); ++i) {
        if (defs[i].name == name) return static_cast<int>(i);
    }
    return -1;
}

}  // namespace

int Layout::markerIndex(const std::string& name) const {
    return indexByName(markers, name);
}

int Layout::groupIndex(const std::string& name) const {
    return indexByName(groups, name);
}

int Layout::blendshapeIndex(const std::string& name) const {
    return indexByName(blendshapes, name);
}

std::vector<int> Layout::regionMarkers(int region) const {
    std::vector<int> out;
    for (std::size_t i = 0; i < markers.size(); ++i) {
        if (markers[i].region == region) out.push_back(static_cast<int>(i));
    }
    return out;
}

std::vector<int> Layout::regionBlendshapes(int region) const {
    std::vector<int> out;
    for (std::size_t i = 0; i < blendshapes.size(); ++i) {
        const int g = blendshapes[i].group;
        if (g >= 0 && static_cast<std::size_t>(g) < groups.size() && groups[g].region == region) {
            out.push_back(static_cast<int>(i));
        }
    }
    return out;
}

}  // namespace facebox
