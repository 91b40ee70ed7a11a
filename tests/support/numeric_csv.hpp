// A numeric CSV as the synths and `facebox replay` write it (a header line, then rows of
// numbers), read whole for a test's comparisons.
#pragma once

#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace facebox::testing {

struct Csv {
    std::vector<std::string> header;
    std::vector<std::vector<double>> rows;
};

inline Csv readCsv(const std::string& path) {
    Csv csv;
    std::ifstream in(path);
    std::string line, cell;
    std::getline(in, line);
    std::stringstream h(line);
    while (std::getline(h, cell, ',')) csv.header.push_back(cell);
    while (std::getline(in, line)) {
        std::vector<double> row;
        std::stringstream s(line);
        while (std::getline(s, cell, ',')) row.push_back(std::stod(cell));
        csv.rows.push_back(std::move(row));
    }
    return csv;
}

}  // namespace facebox::testing
