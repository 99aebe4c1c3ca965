#include "common/csv.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "common/errors.hpp"
#include "common/text_file.hpp"

namespace qcar {
namespace {

std::vector<std::string> split_fields(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream stream(line);
  std::string field;
  while (std::getline(stream, field, ',')) fields.push_back(trim(field));
  if (!line.empty() && line.back() == ',') fields.emplace_back();
  return fields;
}

bool parse_number(const std::string& text, double& out) {
  if (text.empty()) return false;
  errno = 0;
  char* end = nullptr;
  out = std::strtod(text.c_str(), &end);
  // ERANGE with a result below DBL_MIN is an underflow (1e-400 is 0): a
  // number; only an overflow (1e400) is refused.
  const bool overflow = errno == ERANGE && std::fabs(out) > 1.0;
  return end == text.c_str() + text.size() && !overflow;
}

}  // namespace

NumericTable read_numeric_csv(const std::string& path, std::size_t expected_columns) {
  return parse_numeric_csv(read_text_file(path, "CSV file"), path, expected_columns);
}

NumericTable parse_numeric_csv(const std::string& text, const std::string& path, std::size_t expected_columns) {
  constexpr char kByteOrderMark[] = "\xEF\xBB\xBF";
  std::istringstream in(text.compare(0, 3, kByteOrderMark) == 0 ? text.substr(3) : text);
  NumericTable table;
  table.columns.resize(expected_columns);
  std::string line;
  int line_number = 0;
  bool seen_content = false;
  while (std::getline(in, line)) {
    ++line_number;
    const std::string content = trim(line);
    if (content.empty() || content[0] == '#') continue;
    const auto fields = split_fields(content);
    const std::string where = path + ":" + std::to_string(line_number) + ": ";
    std::vector<double> values(fields.size());
    bool numeric = true;
    for (std::size_t i = 0; i < fields.size(); ++i) numeric = numeric && parse_number(fields[i], values[i]);
    if (!numeric && !seen_content) {
      if (fields.size() != expected_columns)
        throw InputError(where + "header has " + std::to_string(fields.size()) + " columns, expected " +
                         std::to_string(expected_columns));
      table.header = fields;
      seen_content = true;
      continue;
    }
    seen_content = true;
    if (fields.size() != expected_columns)
      throw InputError(where + "row has " + std::to_string(fields.size()) + " columns, expected " +
                       std::to_string(expected_columns));
    for (std::size_t i = 0; i < fields.size(); ++i) {
      if (!parse_number(fields[i], values[i]))
        throw InputError(where + "column " + std::to_string(i + 1) + " is not a number: '" + fields[i] + "'");
      if (!std::isfinite(values[i]))
        throw InputError(where + "column " + std::to_string(i + 1) + " is not finite: '" + fields[i] + "'");
      table.columns[i].push_back(values[i]);
    }
    table.line_of_row.push_back(line_number);
  }
  if (in.bad()) throw InputError(path + ": read error");
  if (table.rows() == 0) throw InputError(path + ": no data rows");
  return table;
}

}  // namespace qcar
