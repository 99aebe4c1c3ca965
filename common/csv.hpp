// Reader for numeric CSV files (road profiles, later delay traces).
// A first line that is not numeric is taken as a header. Blank lines and
// lines starting with '#' are skipped, and so is a UTF-8 byte-order mark
// (spreadsheets write one), which would otherwise make the first row look
// like a header. Every failure throws InputError with file:line.
#pragma once

#include <string>
#include <vector>

namespace qcar {

struct NumericTable {
  std::vector<std::string> header;         // empty when the file has none
  std::vector<std::vector<double>> columns;
  std::vector<int> line_of_row;            // source line of each row
  std::size_t rows() const { return line_of_row.size(); }
};

NumericTable read_numeric_csv(const std::string& path, std::size_t expected_columns);
// The same, of text already read; `name` stands for the file in messages.
NumericTable parse_numeric_csv(const std::string& text, const std::string& name, std::size_t expected_columns);

}  // namespace qcar
