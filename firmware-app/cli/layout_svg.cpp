// An SVG picture of a config's dot layout, for docs/LAYOUT.md and for stage hands checking
// their own layouts (`facebox check-config F --svg out.svg`).
//
// Drawn in camera pixels: the camera frame, the outline of a face framed like the default
// layout (a guide only), each region as a tinted rounded hull around its dots, each dot in its
// paint colour at its nominal position with its name, and its search window as a faint
// rectangle; each [[eye]]'s window at rest, dashed. A legend on the right explains the colours
// and says which side is which.
#include "firmware-app/cli/layout_svg.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace facebox {
namespace {

constexpr int kLegendWidth = 330;
const char* const kBlue = "#2346be";   // RGB(35, 70, 190), the renderer's blue paint
const char* const kGreen = "#28a046";  // RGB(40, 160, 70)
const char* const kRegionTints[] = {"#f2c14e", "#5fb6e8", "#e86f5f", "#b07de8", "#7de8b0"};

std::string num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.1f", v);
    std::string s(buf);
    if (s.size() > 2 && s.compare(s.size() - 2, 2, ".0") == 0) s.resize(s.size() - 2);
    return s;
}

std::string escape(const std::string& text) {
    std::string out;
    for (const char c : text) {
        switch (c) {
            case '&': out += "&amp;"; break;
            case '<': out += "&lt;"; break;
            case '>': out += "&gt;"; break;
            case '"': out += "&quot;"; break;
            default: out += c;
        }
    }
    return out;
}

// Convex hull (Andrew's monotone chain), counter-clockwise.
std::vector<Vec2> convexHull(std::vector<Vec2> p) {
    std::sort(p.begin(), p.end(), [](Vec2 a, Vec2 b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
    if (p.size() < 3) return p;
    const auto cross = [](Vec2 o, Vec2 a, Vec2 b) {
        return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
    };
    std::vector<Vec2> h(2 * p.size());
    std::size_t k = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
        while (k >= 2 && cross(h[k - 2], h[k - 1], p[i]) <= 0) --k;
        h[k++] = p[i];
    }
    for (std::size_t i = p.size() - 1, t = k + 1; i > 0; --i) {
        while (k >= t && cross(h[k - 2], h[k - 1], p[i - 1]) <= 0) --k;
        h[k++] = p[i - 1];
    }
    h.resize(k - 1);
    return h;
}

// Regions: a fat, rounded stroke around the hull of their dots pads it by half its width.
void drawRegions(std::string& svg, const Layout& layout, double pad) {
    for (std::size_t r = 0; r < layout.regions.size(); ++r) {
        std::vector<Vec2> points;
        for (const MarkerDef& m : layout.markers) {
            if (m.region == static_cast<int>(r)) points.push_back(m.at);
        }
        const std::vector<Vec2> hull = convexHull(points);
        if (hull.empty()) continue;
        const char* tint = kRegionTints[r % std::size(kRegionTints)];
        std::string pts;
        for (const Vec2& p : hull) pts += num(p.x) + "," + num(p.y) + " ";
        // Opacity on the group, so fill and stroke overlapping do not show as a ring.
        svg += "  <g opacity=\"0.2\"><polygon points=\"" + pts + "\" fill=\"" + tint + "\" stroke=\"" +
               tint + "\" stroke-width=\"" + num(2 * pad) + "\" stroke-linejoin=\"round\"/></g>\n";
    }
}

// The face outline the renderer draws for the default framing (1280x720, scaled).
void drawFace(std::string& svg, int w, int h) {
    const double sx = w / 1280.0;
    const double sy = h / 720.0;
    std::string d;
    for (int i = 0; i <= 72; ++i) {
        const double a = i * 6.283185307179586 / 72.0;
        const double ny = -std::cos(a);
        const double taper = ny > 0 ? 1.0 - 0.15 * ny * ny : 1.0;
        const double x = 640.0 + 280.0 * std::sin(a) * taper;
        const double y = 365.0 + 330.0 * ny;
        d += i == 0 ? 'M' : 'L';
        d += num(x * sx) + "," + num(y * sy) + " ";
    }
    svg += "  <path d=\"" + d + "Z\" fill=\"#cd967d\" fill-opacity=\"0.22\" stroke=\"#cd967d\" "
           "stroke-width=\"2\" stroke-dasharray=\"6 6\"/>\n";
}

void drawMarkers(std::string& svg, const Layout& layout, int w) {
    const double radius = 5.0 * w / 1280.0;
    const double mid = w / 2.0;
    for (const MarkerDef& m : layout.markers) {
        const char* color = m.color == MarkerColor::Blue ? kBlue : kGreen;
        svg += "  <rect x=\"" + num(m.at.x - m.window_w / 2.0) + "\" y=\"" + num(m.at.y - m.window_h / 2.0) +
               "\" width=\"" + num(m.window_w) + "\" height=\"" + num(m.window_h) + "\" fill=\"" + color +
               "\" fill-opacity=\"0.07\" stroke=\"" + color + "\" stroke-opacity=\"0.55\" stroke-width=\"1\"/>\n";
        svg += "  <circle cx=\"" + num(m.at.x) + "\" cy=\"" + num(m.at.y) + "\" r=\"" + num(radius) +
               "\" fill=\"" + color + "\" stroke=\"#ffffff\" stroke-width=\"1\"/>\n";
        // Labels point away from the midline; dots on the midline get theirs above.
        double lx = m.at.x;
        double ly = m.at.y - radius - 3.0;
        const char* anchor = "middle";
        if (m.at.x > mid + 5.0) {
            lx = m.at.x + radius + 3.0;
            ly = m.at.y - 3.0;
            anchor = "start";
        } else if (m.at.x < mid - 5.0) {
            lx = m.at.x - radius - 3.0;
            ly = m.at.y - 3.0;
            anchor = "end";
        }
        svg += "  <text x=\"" + num(lx) + "\" y=\"" + num(ly) + "\" text-anchor=\"" + anchor +
               "\" class=\"label\">" + escape(m.name) + "</text>\n";
    }
}

// Each [[eye]]'s window where it sits at rest (its anchors at `at`), dashed, named by side.
void drawEyes(std::string& svg, const Layout& layout) {
    for (const EyeDef& e : layout.eyes) {
        Vec2 mean{};
        for (const int a : e.anchors) mean = mean + layout.markers[static_cast<std::size_t>(a)].at;
        const Vec2 c = (1.0F / static_cast<float>(e.anchors.size())) * mean + e.offset;
        svg += "  <rect x=\"" + num(c.x - e.window_w / 2.0) + "\" y=\"" +
               num(c.y - e.window_h / 2.0) + "\" width=\"" + num(e.window_w) + "\" height=\"" +
               num(e.window_h) +
               "\" fill=\"none\" stroke=\"#555\" stroke-width=\"1.5\" stroke-dasharray=\"4 3\"/>\n";
        svg += "  <text x=\"" + num(c.x) + "\" y=\"" + num(c.y + e.window_h / 2.0 - 4.0) +
               "\" text-anchor=\"middle\" class=\"label\">" +
               (e.side == EyeSide::Left ? "eye left" : "eye right") + "</text>\n";
    }
}

void drawLegend(std::string& svg, const Config& config, const Rect& view) {
    const Layout& layout = config.layout;
    const double x = view.x1 + 20.0;
    double y = view.y0 + 36.0;
    const auto line = [&](const std::string& text, const char* cls = "legend") {
        svg += "  <text x=\"" + num(x) + "\" y=\"" + num(y) + "\" class=\"" + cls + "\">" + escape(text) + "</text>\n";
        y += 20.0;
    };
    line("facebox dot layout", "title");
    y += 6.0;
    int blue = 0;
    for (const MarkerDef& m : layout.markers) blue += m.color == MarkerColor::Blue ? 1 : 0;
    const auto swatch = [&](const char* color, const std::string& text) {
        svg += "  <circle cx=\"" + num(x + 6) + "\" cy=\"" + num(y - 5) + "\" r=\"6\" fill=\"" + color + "\"/>\n";
        svg += "  <text x=\"" + num(x + 20) + "\" y=\"" + num(y) + "\" class=\"legend\">" + escape(text) + "</text>\n";
        y += 22.0;
    };
    swatch(kBlue, "blue (eyeliner): " + std::to_string(blue) + " dots");
    swatch(kGreen, "green (face paint): " + std::to_string(layout.markers.size() - blue) + " dots");
    svg += "  <rect x=\"" + num(x) + "\" y=\"" + num(y - 12) + "\" width=\"12\" height=\"14\" fill=\"none\" "
           "stroke=\"#999\"/>\n";
    svg += "  <text x=\"" + num(x + 20) + "\" y=\"" + num(y) + "\" class=\"legend\">search window</text>\n";
    if (!layout.eyes.empty()) {
        y += 22.0;
        svg += "  <rect x=\"" + num(x) + "\" y=\"" + num(y - 12) +
               "\" width=\"12\" height=\"14\" fill=\"none\" "
               "stroke=\"#555\" stroke-dasharray=\"4 3\"/>\n";
        svg += "  <text x=\"" + num(x + 20) + "\" y=\"" + num(y) +
               "\" class=\"legend\">eye window (at rest)</text>\n";
    }
    y += 28.0;
    line("regions (solved separately):");
    for (std::size_t r = 0; r < layout.regions.size(); ++r) {
        const auto members = layout.regionMarkers(static_cast<int>(r));
        const char* tint = kRegionTints[r % std::size(kRegionTints)];
        svg += "  <rect x=\"" + num(x) + "\" y=\"" + num(y - 12) + "\" width=\"12\" height=\"14\" fill=\"" + tint +
               "\" fill-opacity=\"0.5\"/>\n";
        svg += "  <text x=\"" + num(x + 20) + "\" y=\"" + num(y) + "\" class=\"legend\">" +
               escape(layout.regions[r]) + ": " + std::to_string(members.size()) + " dots</text>\n";
        y += 22.0;
    }
    y += 10.0;
    line(std::to_string(layout.groups.size()) + " poses, " + std::to_string(layout.blendshapes.size()) +
         " blendshapes");
    line("camera " + std::to_string(config.camera.width) + "x" + std::to_string(config.camera.height) +
         " px, seen from the front:");
    line("the actor's LEFT (_l) is on the RIGHT.");
    line("Dashed: face outline of the default");
    line("framing (a guide only). Shown: the part");
    line("of the frame from (" + std::to_string(view.x0) + ", " + std::to_string(view.y0) + ") to (" +
         std::to_string(view.x1) + ", " + std::to_string(view.y1) + ").");
}

// The part of the frame worth showing: every search window plus a margin, within the frame.
Rect viewOf(const Config& config) {
    const int w = config.camera.width;
    const int h = config.camera.height;
    Rect r{w, h, 0, 0};
    for (const MarkerDef& m : config.layout.markers) {
        r.x0 = std::min(r.x0, static_cast<int>(m.at.x - m.window_w / 2.0F) - 100);
        r.y0 = std::min(r.y0, static_cast<int>(m.at.y - m.window_h / 2.0F) - 70);
        r.x1 = std::max(r.x1, static_cast<int>(m.at.x + m.window_w / 2.0F) + 100);
        r.y1 = std::max(r.y1, static_cast<int>(m.at.y + m.window_h / 2.0F) + 70);
    }
    r = {std::max(r.x0, 0), std::max(r.y0, 0), std::min(r.x1, w), std::min(r.y1, h)};
    return r.empty() ? Rect{0, 0, w, h} : r;
}

}  // namespace

std::string layoutSvg(const Config& config) {
    const int w = config.camera.width;
    const int h = config.camera.height;
    const Rect view = viewOf(config);
    const int vw = view.width() + kLegendWidth;
    const int vh = std::max(view.height(), 330);
    std::string svg;
    svg += "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
    svg += "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + std::to_string(vw) + "\" height=\"" +
           std::to_string(vh) + "\" viewBox=\"" + std::to_string(view.x0) + " " + std::to_string(view.y0) +
           " " + std::to_string(vw) + " " + std::to_string(vh) + "\" font-family=\"sans-serif\">\n";
    svg += "  <style>.label{font-size:10px;fill:#f4f4f4;stroke:#1c1a19;stroke-width:2.5px;"
           "paint-order:stroke}.legend{font-size:13px;fill:#222}.title{font-size:17px;"
           "font-weight:bold;fill:#222}</style>\n";
    svg += "  <rect x=\"" + std::to_string(view.x0) + "\" y=\"" + std::to_string(view.y0) + "\" width=\"" +
           std::to_string(vw) + "\" height=\"" + std::to_string(vh) + "\" fill=\"#ffffff\"/>\n";
    svg += "  <rect x=\"" + std::to_string(view.x0) + "\" y=\"" + std::to_string(view.y0) + "\" width=\"" +
           std::to_string(view.width()) + "\" height=\"" + std::to_string(view.height()) +
           "\" fill=\"#2e2926\"/>\n";
    drawFace(svg, w, h);
    drawRegions(svg, config.layout, 22.0 * w / 1280.0);
    drawMarkers(svg, config.layout, w);
    drawEyes(svg, config.layout);
    drawLegend(svg, config, view);
    svg += "</svg>\n";
    return svg;
}

}  // namespace facebox
