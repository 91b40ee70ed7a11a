// Name tables of the box's typed contracts (box_state.hpp, command_result.hpp).
#include "firmware-app/daemon/box_state.hpp"

#include "firmware-app/daemon/command_result.hpp"

namespace facebox {

std::string_view boxStateName(BoxState state) {
    switch (state) {
        case BoxState::NoCamera: return "no camera";
        case BoxState::Searching: return "searching";
        case BoxState::Tracking: return "tracking";
        case BoxState::Calibrating: return "calibrating";
    }
    return "?";
}

std::string_view commandErrorName(CommandError error) {
    switch (error) {
        case CommandError::None: return "ok";
        case CommandError::Refused: return "refused";
        case CommandError::Invalid: return "invalid";
        case CommandError::NotFound: return "not found";
        case CommandError::NoSpace: return "no space";
        case CommandError::Unavailable: return "unavailable";
        case CommandError::Internal: return "internal";
    }
    return "?";
}

}  // namespace facebox
