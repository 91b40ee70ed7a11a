// [camera.controls] on a V4L2 device: enumerate every control (VIDIOC_QUERY_EXT_CTRL with
// NEXT_CTRL | NEXT_COMPOUND, menus via VIDIOC_QUERYMENU), find the configured ones by the
// names v4l2-ctl prints, range-check, set them one at a time in file order (so
// "auto_exposure = 1" before "exposure_time_absolute = 200" works: the second is only
// writable once the first is applied) and read them back.
#include <cerrno>

#include "hal/v4l2_device.hpp"

namespace facebox {

using v4l2::ControlDesc;

namespace {

void queryMenu(V4l2Device& dev, ControlDesc& c) {
    // Menus are small (a handful of entries); the bound only guards against a driver bug.
    if (c.maximum - c.minimum > 1024) return;
    for (std::int64_t i = c.minimum; i <= c.maximum; ++i) {
        v4l2_querymenu m{};
        m.id = c.id;
        m.index = static_cast<std::uint32_t>(i);
        if (dev.ioctl(VIDIOC_QUERYMENU, &m) != 0) continue;  // holes are normal
        if (c.type == V4L2_CTRL_TYPE_INTEGER_MENU) {
            c.menu.emplace_back(i, std::to_string(m.value));
        } else {
            c.menu.emplace_back(i, reinterpret_cast<const char*>(m.name));
        }
    }
}

bool readable(const ControlDesc& c) {
    if ((c.flags & (V4L2_CTRL_FLAG_WRITE_ONLY | V4L2_CTRL_FLAG_DISABLED)) != 0) return false;
    switch (c.type) {
        case V4L2_CTRL_TYPE_INTEGER:
        case V4L2_CTRL_TYPE_BOOLEAN:
        case V4L2_CTRL_TYPE_MENU:
        case V4L2_CTRL_TYPE_INTEGER_MENU:
        case V4L2_CTRL_TYPE_INTEGER64:
        case V4L2_CTRL_TYPE_BITMASK:
            return true;
        default:
            return false;
    }
}

// VIDIOC_G_EXT_CTRLS / S_EXT_CTRLS on one control. Returns 0 or the errno.
int accessControl(V4l2Device& dev, const ControlDesc& c, unsigned long request,
                  std::int64_t& value) {
    v4l2_ext_control ctrl{};
    ctrl.id = c.id;
    const bool wide = c.type == V4L2_CTRL_TYPE_INTEGER64;
    if (wide) {
        ctrl.value64 = value;
    } else {
        ctrl.value = static_cast<std::int32_t>(value);
    }
    v4l2_ext_controls list{};
    list.which = V4L2_CTRL_WHICH_CUR_VAL;
    list.count = 1;
    list.controls = &ctrl;
    const int err = dev.ioctl(request, &list);
    if (err == 0) value = wide ? ctrl.value64 : ctrl.value;
    return err;
}

std::optional<std::int64_t> currentValue(V4l2Device& dev, const ControlDesc& c) {
    if (!readable(c)) return std::nullopt;
    std::int64_t v = 0;
    if (accessControl(dev, c, VIDIOC_G_EXT_CTRLS, v) != 0) return std::nullopt;
    return v;
}

CameraResult setOne(V4l2Device& dev, const V4l2Settings& s, const ControlDesc& c,
                    const std::string& name, std::int64_t value) {
    const std::string where =
        "[camera.controls]" +
        (s.controls_line > 0 ? " line " + std::to_string(s.controls_line) : "") + ": " +
        dev.path() + ": ";
    if (auto why = v4l2::checkControlValue(c, value)) {
        return CameraResult::failure(CameraErrorKind::BadControl, where + *why);
    }
    std::int64_t v = value;
    const int err = accessControl(dev, c, VIDIOC_S_EXT_CTRLS, v);
    if (err == 0) return CameraResult::success();
    if (v4l2::errnoKind(err) == CameraErrorKind::NoDevice) {
        return ioctlFailure(dev.path() + ": VIDIOC_S_EXT_CTRLS", err);
    }
    std::string hint;
    if (err == EACCES || (c.flags & V4L2_CTRL_FLAG_INACTIVE) != 0) {
        hint =
            " (is it inactive while an automatic mode is on? turn that mode off first, "
            "on an earlier line of [camera.controls])";
    }
    return CameraResult::failure(CameraErrorKind::BadControl,
                                 where + name + " = " + std::to_string(value) +
                                     ": the driver refused it: " + errnoText(err) + hint);
}

}  // namespace

std::vector<ControlDesc> enumerateControls(V4l2Device& dev) {
    std::vector<ControlDesc> controls;
    constexpr std::uint32_t kNext = V4L2_CTRL_FLAG_NEXT_CTRL | V4L2_CTRL_FLAG_NEXT_COMPOUND;
    std::uint32_t id = kNext;
    for (;;) {
        v4l2_query_ext_ctrl q{};
        q.id = id;
        if (dev.ioctl(VIDIOC_QUERY_EXT_CTRL, &q) != 0) break;  // EINVAL: no more controls
        id = q.id | kNext;
        if (q.type == V4L2_CTRL_TYPE_CTRL_CLASS || (q.flags & V4L2_CTRL_FLAG_DISABLED) != 0) {
            continue;
        }
        ControlDesc c;
        c.id = q.id;
        c.label = q.name;
        c.name = v4l2::controlVarName(c.label);
        c.type = q.type;
        c.minimum = q.minimum;
        c.maximum = q.maximum;
        c.step = q.step;
        c.default_value = q.default_value;
        c.flags = q.flags;
        if (c.type == V4L2_CTRL_TYPE_MENU || c.type == V4L2_CTRL_TYPE_INTEGER_MENU)
            queryMenu(dev, c);
        controls.push_back(std::move(c));
    }
    return controls;
}

CameraResult applyControls(V4l2Device& dev, const V4l2Settings& s, CameraInfo& info) {
    const std::vector<ControlDesc> controls = enumerateControls(dev);
    std::vector<const ControlDesc*> chosen;
    // Every name is checked before anything is set: one error lists all the camera has.
    for (const auto& [name, value] : s.controls) {
        const ControlDesc* c = v4l2::findControl(controls, name);
        if (c == nullptr) {
            return CameraResult::failure(
                CameraErrorKind::BadControl,
                v4l2::unknownControlMessage(name, controls, dev.path(), s.controls_line));
        }
        chosen.push_back(c);
    }
    for (std::size_t i = 0; i < chosen.size(); ++i) {
        auto r = setOne(dev, s, *chosen[i], s.controls[i].first, s.controls[i].second);
        if (!r) return r;
    }
    info.applied.clear();
    for (std::size_t i = 0; i < chosen.size(); ++i) {
        const auto v = currentValue(dev, *chosen[i]);
        info.applied.emplace_back(chosen[i]->name, v.value_or(s.controls[i].second));
    }
    // Enumerate again: setting a mode changes other controls' flags (inactive) and values.
    info.controls.clear();
    for (const ControlDesc& c : enumerateControls(dev)) {
        info.controls.push_back(v4l2::toCameraControl(c, currentValue(dev, c)));
    }
    return CameraResult::success();
}

}  // namespace facebox
