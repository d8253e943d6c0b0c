// The register contract is written down in three places: the C++ header
// (include/softpick/arm/register_map.hpp), the URScript program
// (firmware/softpick.script) and its documentation (firmware/README.md). These
// tests parse the script and the README and compare every number with the C++
// constant it names, so editing one side alone fails here.
//
// The checks are functions returning a list of problems, so that the tests can
// also show that each check fails on a doctored copy (a check that cannot fail
// proves nothing).
// GCC 12 reports a false -Wmaybe-uninitialized inside <regex> (the std::function
// in its NFA states) in optimised sanitizer builds; this file only parses text.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <map>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "softpick/arm/register_map.hpp"

namespace softpick {
namespace {

enum class Kind { input_int, input_double, output_int, modbus_gp };

const char* kind_name(Kind k) {
  switch (k) {
    case Kind::input_int:
      return "input int";
    case Kind::input_double:
      return "input double";
    case Kind::output_int:
      return "output int";
    case Kind::modbus_gp:
      return "Modbus GP";
  }
  return "?";
}

struct Register {
  std::string name;  ///< C++ constant without "regs::"
  int number;
  Kind kind;
  int width;  ///< registers occupied (a pose is 6 doubles or 12 Modbus words)
};

struct Code {
  std::string name;  ///< "kContractVersion" or "Enum::value"
  int value;
};

struct Contract {
  std::vector<Register> registers;
  std::vector<Code> codes;

  const Register* find_register(const std::string& name) const {
    for (const auto& r : registers)
      if (r.name == name) return &r;
    return nullptr;
  }
  const Code* find_code(const std::string& name) const {
    for (const auto& c : codes)
      if (c.name == name) return &c;
    return nullptr;
  }
};

template <typename E>
int as_int(E e) {
  return static_cast<int>(e);
}

// The contract as compiled from the header. Adding a constant to the header
// without listing it here fails HeaderHasNoConstantMissingFromTheTestTable.
Contract header_contract() {
  using namespace regs;
  Contract c;
  c.registers = {
      {"kInCommandCode", kInCommandCode, Kind::input_int, 1},
      {"kInSequence", kInSequence, Kind::input_int, 1},
      {"kInHeartbeat", kInHeartbeat, Kind::input_int, 1},
      {"kInWatchdogTimeoutMs", kInWatchdogTimeoutMs, Kind::input_int, 1},
      {"kInValve", kInValve, Kind::input_int, 1},
      {"kInPoseFirst", kInPoseFirst, Kind::input_double, 6},
      {"kInSpeed", kInSpeed, Kind::input_double, 1},
      {"kInAcceleration", kInAcceleration, Kind::input_double, 1},
      {"kOutAckSequence", kOutAckSequence, Kind::output_int, 1},
      {"kOutProgramState", kOutProgramState, Kind::output_int, 1},
      {"kOutContractVersion", kOutContractVersion, Kind::output_int, 1},
      {"kOutErrorCode", kOutErrorCode, Kind::output_int, 1},
      {"kOutValveState", kOutValveState, Kind::output_int, 1},
      {"kMbCommandCode", kMbCommandCode, Kind::modbus_gp, 1},
      {"kMbSequence", kMbSequence, Kind::modbus_gp, 1},
      {"kMbHeartbeat", kMbHeartbeat, Kind::modbus_gp, 1},
      {"kMbPoseFirst", kMbPoseFirst, Kind::modbus_gp, 12},
      {"kMbSpeed", kMbSpeed, Kind::modbus_gp, 2},
      {"kMbAcceleration", kMbAcceleration, Kind::modbus_gp, 2},
      {"kMbWatchdogTimeoutMs", kMbWatchdogTimeoutMs, Kind::modbus_gp, 1},
      {"kMbValve", kMbValve, Kind::modbus_gp, 1},
      {"kMbGeneration", kMbGeneration, Kind::modbus_gp, 1},
      {"kMbAckSequence", kMbAckSequence, Kind::modbus_gp, 1},
      {"kMbProgramState", kMbProgramState, Kind::modbus_gp, 1},
      {"kMbContractVersion", kMbContractVersion, Kind::modbus_gp, 1},
      {"kMbErrorCode", kMbErrorCode, Kind::modbus_gp, 1},
      {"kMbValveState", kMbValveState, Kind::modbus_gp, 1},
  };
  c.codes = {
      {"kContractVersion", kContractVersion},
      {"CommandCode::none", as_int(CommandCode::none)},
      {"CommandCode::move_linear", as_int(CommandCode::move_linear)},
      {"CommandCode::move_joint", as_int(CommandCode::move_joint)},
      {"CommandCode::stop", as_int(CommandCode::stop)},
      {"CommandCode::servo_linear", as_int(CommandCode::servo_linear)},
      {"ProgramState::idle", as_int(ProgramState::idle)},
      {"ProgramState::moving", as_int(ProgramState::moving)},
      {"ProgramState::done", as_int(ProgramState::done)},
      {"ProgramState::error", as_int(ProgramState::error)},
      {"ProgramState::watchdog", as_int(ProgramState::watchdog)},
      {"ValveOutput::vented", as_int(ValveOutput::vented)},
      {"ValveOutput::energised", as_int(ValveOutput::energised)},
      {"ValveOutput::not_wired", as_int(ValveOutput::not_wired)},
      {"ValveOutput::watchdog_vented", as_int(ValveOutput::watchdog_vented)},
      {"ProgramError::none", as_int(ProgramError::none)},
      {"ProgramError::unreachable", as_int(ProgramError::unreachable)},
      {"ProgramError::bad_command", as_int(ProgramError::bad_command)},
      {"ProgramError::protective_stop", as_int(ProgramError::protective_stop)},
  };
  return c;
}

// Header constants that are deliberately not registers of the contract.
const std::set<std::string> kNotContractRegisters = {
    "kRtdeFirstRegister", "kRtdeLastRegister", "kMbFirstRegister", "kMbLastRegister",
    "kMbTcpPoseFirst",  // UR's own read-only register, not softpick's
};

std::string read_text(const std::string& relative) {
  const std::string path = std::string(SOFTPICK_SOURCE_DIR) + "/" + relative;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::string join(const std::vector<std::string>& problems) {
  std::string all;
  for (const auto& p : problems) all += "  " + p + "\n";
  return all;
}

bool mentions(const std::vector<std::string>& problems, const std::string& what) {
  return std::any_of(problems.begin(), problems.end(),
                     [&](const std::string& p) { return p.find(what) != std::string::npos; });
}

// ---- the contract itself: ranges and overlaps ----------------------------------

std::vector<std::string> check_layout(const Contract& c) {
  std::vector<std::string> problems;
  for (const auto& r : c.registers) {
    const bool modbus = r.kind == Kind::modbus_gp;
    const int lo = modbus ? 128 : 24;
    const int hi = modbus ? 255 : 47;
    const int last = r.number + r.width - 1;
    if (r.number < lo || last > hi) {
      problems.push_back("regs::" + r.name + " occupies " + std::to_string(r.number) + ".." + std::to_string(last) +
                         ", outside the " + kind_name(r.kind) + " range " + std::to_string(lo) + ".." +
                         std::to_string(hi));
    }
  }
  for (std::size_t i = 0; i < c.registers.size(); ++i) {
    for (std::size_t j = i + 1; j < c.registers.size(); ++j) {
      const auto& a = c.registers[i];
      const auto& b = c.registers[j];
      if (a.kind != b.kind) continue;
      const bool overlap = a.number <= b.number + b.width - 1 && b.number <= a.number + a.width - 1;
      if (overlap) {
        problems.push_back("regs::" + a.name + " (" + std::to_string(a.number) + ", width " + std::to_string(a.width) +
                           ") and regs::" + b.name + " (" + std::to_string(b.number) + ", width " +
                           std::to_string(b.width) + ") overlap among " + kind_name(a.kind) + " registers");
      }
    }
  }
  return problems;
}

// ---- firmware/softpick.script ------------------------------------------------------

// "REG_IN_SPEED" → the kind its prefix promises.
std::optional<std::vector<Kind>> kinds_for_script_prefix(const std::string& var) {
  if (var.rfind("REG_IN_", 0) == 0) return std::vector<Kind>{Kind::input_int, Kind::input_double};
  if (var.rfind("REG_OUT_", 0) == 0) return std::vector<Kind>{Kind::output_int};
  if (var.rfind("REG_MB_", 0) == 0) return std::vector<Kind>{Kind::modbus_gp};
  return std::nullopt;
}

// kInSequence / kOutAckSequence / kMbAckSequence → "Sequence" / "AckSequence".
std::string meaning_of(const std::string& cpp_name) {
  for (const char* prefix : {"kIn", "kOut", "kMb"}) {
    const std::string p = prefix;
    if (cpp_name.rfind(p, 0) == 0) return cpp_name.substr(p.size());
  }
  return cpp_name;
}

std::vector<std::string> check_script(const std::string& text, const Contract& c) {
  std::vector<std::string> problems;
  static const std::regex tagged(
      R"(^\s*global\s+([A-Z][A-Z0-9_]*)\s*=\s*(-?[0-9]+)\s*#\s*regs::([A-Za-z_][A-Za-z0-9_:]*)\s*$)");
  static const std::regex reg_global(R"(^\s*global\s+(REG_[A-Z0-9_]*)\b)");
  static const std::regex contract_line(R"(^\s*#\s*softpick-contract:\s*(\S+)\s*$)");

  std::map<std::string, int> seen;                // C++ name → times tagged
  std::map<std::string, std::string> var_to_cpp;  // script variable → C++ name
  int contract_lines = 0;
  const auto lines = lines_of(text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string& line = lines[i];
    const std::string where = "softpick.script:" + std::to_string(i + 1) + ": ";
    std::smatch m;
    if (std::regex_search(line, m, contract_line)) {
      ++contract_lines;
      if (m[1].str() != std::to_string(c.find_code("kContractVersion")->value)) {
        problems.push_back(where + "header says softpick-contract " + m[1].str() +
                           " but regs::kContractVersion = " + std::to_string(c.find_code("kContractVersion")->value));
      }
      continue;
    }
    if (std::regex_match(line, m, tagged)) {
      const std::string var = m[1];
      const int value = std::stoi(m[2]);
      const std::string cpp = m[3];
      ++seen[cpp];
      var_to_cpp[var] = cpp;
      if (const Register* r = c.find_register(cpp)) {
        if (value != r->number) {
          problems.push_back(where + var + " = " + std::to_string(value) + " but regs::" + cpp + " = " +
                             std::to_string(r->number));
        }
        const auto kinds = kinds_for_script_prefix(var);
        if (!kinds || std::find(kinds->begin(), kinds->end(), r->kind) == kinds->end()) {
          problems.push_back(where + var + " names regs::" + cpp + ", a " + kind_name(r->kind) +
                             " register; its prefix says otherwise");
        }
      } else if (const Code* code = c.find_code(cpp)) {
        if (value != code->value) {
          problems.push_back(where + var + " = " + std::to_string(value) + " but regs::" + cpp + " = " +
                             std::to_string(code->value));
        }
      } else {
        problems.push_back(where + var + " names regs::" + cpp + ", which is not in the contract");
      }
      continue;
    }
    if (std::regex_search(line, m, reg_global)) {
      problems.push_back(where + m[1].str() + " is a register without a '# regs::kName' tag");
    }
  }
  if (contract_lines != 1) {
    problems.push_back("softpick.script has " + std::to_string(contract_lines) +
                       " '# softpick-contract:' lines, expected 1");
  }
  for (const auto& r : c.registers) {
    if (seen[r.name] == 0) problems.push_back("regs::" + r.name + " does not appear in softpick.script");
    if (seen[r.name] > 1) problems.push_back("regs::" + r.name + " is tagged more than once in softpick.script");
  }
  for (const auto& code : c.codes) {
    if (seen[code.name] == 0) problems.push_back("regs::" + code.name + " does not appear in softpick.script");
    if (seen[code.name] > 1) problems.push_back("regs::" + code.name + " is tagged more than once in softpick.script");
  }

  // Registers are only ever addressed through the named globals.
  static const std::regex literal_access(
      R"(\b(read_input_integer_register|read_input_float_register|write_output_integer_register|)"
      R"(write_output_float_register|read_port_register|write_port_register)\(\s*[0-9])");
  for (std::size_t i = 0; i < lines.size(); ++i) {
    std::smatch m;
    if (std::regex_search(lines[i], m, literal_access)) {
      problems.push_back("softpick.script:" + std::to_string(i + 1) + ": " + m[1].str() +
                         " called with a literal register number");
    }
  }

  // Each abstraction call pairs an RTDE register and a Modbus register of the
  // same meaning and of the right kinds; direct calls use the right kind.
  auto kind_of_var = [&](const std::string& var) -> const Register* {
    const auto it = var_to_cpp.find(var);
    return it == var_to_cpp.end() ? nullptr : c.find_register(it->second);
  };
  static const std::regex pair_call(R"(\b(read_cmd_int|read_cmd_float|write_status)\(\s*(REG_\w+)\s*,\s*(REG_\w+))");
  static const std::regex direct_call(
      R"(\b(read_input_integer_register|read_input_float_register|write_output_integer_register|)"
      R"(read_port_register|write_port_register)\(\s*(REG_\w+))");
  const std::map<std::string, Kind> pair_rtde_kind = {
      {"read_cmd_int", Kind::input_int}, {"read_cmd_float", Kind::input_double}, {"write_status", Kind::output_int}};
  const std::map<std::string, Kind> direct_kind = {{"read_input_integer_register", Kind::input_int},
                                                   {"read_input_float_register", Kind::input_double},
                                                   {"write_output_integer_register", Kind::output_int},
                                                   {"read_port_register", Kind::modbus_gp},
                                                   {"write_port_register", Kind::modbus_gp}};
  int pair_calls = 0;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string where = "softpick.script:" + std::to_string(i + 1) + ": ";
    const std::string& line = lines[i];
    for (auto it = std::sregex_iterator(line.begin(), line.end(), pair_call); it != std::sregex_iterator(); ++it) {
      ++pair_calls;
      const std::string fn = (*it)[1];
      const Register* rtde = kind_of_var((*it)[2]);
      const Register* mb = kind_of_var((*it)[3]);
      if (!rtde || !mb) {
        problems.push_back(where + fn + " uses an untagged register variable");
        continue;
      }
      if (rtde->kind != pair_rtde_kind.at(fn) || mb->kind != Kind::modbus_gp) {
        problems.push_back(where + fn + "(regs::" + rtde->name + ", regs::" + mb->name + "): wrong register kinds");
      }
      if (meaning_of(rtde->name) != meaning_of(mb->name)) {
        problems.push_back(where + fn + " pairs regs::" + rtde->name + " with regs::" + mb->name);
      }
    }
    for (auto it = std::sregex_iterator(line.begin(), line.end(), direct_call); it != std::sregex_iterator(); ++it) {
      const std::string fn = (*it)[1];
      const Register* r = kind_of_var((*it)[2]);
      if (!r) {
        problems.push_back(where + fn + " uses an untagged register variable");
      } else if (r->kind != direct_kind.at(fn)) {
        problems.push_back(where + fn + "(regs::" + r->name + "): regs::" + r->name + " is a " + kind_name(r->kind) +
                           " register");
      }
    }
  }
  if (pair_calls == 0) problems.push_back("softpick.script: no read_cmd_int/read_cmd_float/write_status calls found");
  return problems;
}

// ---- firmware/README.md ------------------------------------------------------------

std::optional<Kind> kind_from_readme(const std::string& cell) {
  if (cell == "input int") return Kind::input_int;
  if (cell == "input double") return Kind::input_double;
  if (cell == "output int") return Kind::output_int;
  if (cell == "Modbus GP") return Kind::modbus_gp;
  return std::nullopt;
}

std::vector<std::string> table_cells(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  for (std::size_t i = 1; i < line.size(); ++i) {  // line[0] is the leading '|'
    if (line[i] == '|') {
      const auto b = cell.find_first_not_of(' ');
      const auto e = cell.find_last_not_of(' ');
      cells.push_back(b == std::string::npos ? "" : cell.substr(b, e - b + 1));
      cell.clear();
    } else {
      cell += line[i];
    }
  }
  return cells;
}

std::vector<std::string> check_readme(const std::string& text, const Contract& c) {
  std::vector<std::string> problems;
  static const std::regex constant(R"(^`regs::([A-Za-z_][A-Za-z0-9_:]*)`$)");
  // "24", "24–29" (en dash) or "24-29"
  static const std::regex number_or_range("^([0-9]+)(?:\\s*(?:\xE2\x80\x93|-)\\s*([0-9]+))?$");
  static const std::regex version(R"(Contract version: \*\*([0-9]+)\*\*)");

  std::map<std::string, int> seen;
  const auto lines = lines_of(text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string& line = lines[i];
    if (line.empty() || line[0] != '|') continue;
    const std::string where = "README.md:" + std::to_string(i + 1) + ": ";
    const auto cells = table_cells(line);
    std::smatch name_match;
    if (cells.size() < 3 || !std::regex_match(cells.back(), name_match, constant)) continue;
    const std::string cpp = name_match[1];
    ++seen[cpp];
    std::smatch num;
    if (!std::regex_match(cells[1], num, number_or_range)) {
      problems.push_back(where + "regs::" + cpp + ": cannot read the number '" + cells[1] + "'");
      continue;
    }
    const int first = std::stoi(num[1]);
    const int last = num[2].matched ? std::stoi(num[2]) : first;
    if (const Register* r = c.find_register(cpp)) {
      if (first != r->number || last - first + 1 != r->width) {
        problems.push_back(where + "regs::" + cpp + " is listed as " + cells[1] + " but is " +
                           std::to_string(r->number) + " (width " + std::to_string(r->width) + ")");
      }
      const auto kind = kind_from_readme(cells[0]);
      if (!kind || *kind != r->kind) {
        problems.push_back(where + "regs::" + cpp + " is listed as kind '" + cells[0] + "' but is " +
                           kind_name(r->kind));
      }
    } else if (const Code* code = c.find_code(cpp)) {
      if (num[2].matched || first != code->value) {
        problems.push_back(where + "regs::" + cpp + " is listed as " + cells[1] + " but is " +
                           std::to_string(code->value));
      }
    } else {
      problems.push_back(where + "regs::" + cpp + " is not in the contract");
    }
  }
  for (const auto& r : c.registers) {
    if (seen[r.name] != 1) {
      problems.push_back("regs::" + r.name + " has " + std::to_string(seen[r.name]) +
                         " rows in README.md's register table, expected 1");
    }
  }
  for (const auto& code : c.codes) {
    if (code.name == "kContractVersion") continue;  // stated in prose, checked below
    if (seen[code.name] != 1) {
      problems.push_back("regs::" + code.name + " has " + std::to_string(seen[code.name]) +
                         " rows in README.md's code table, expected 1");
    }
  }
  std::smatch v;
  if (!std::regex_search(text, v, version)) {
    problems.push_back("README.md does not state 'Contract version: **N**'");
  } else if (std::stoi(v[1]) != c.find_code("kContractVersion")->value) {
    problems.push_back("README.md states contract version " + v[1].str() +
                       " but regs::kContractVersion = " + std::to_string(c.find_code("kContractVersion")->value));
  }
  return problems;
}

// ---- include/softpick/arm/register_map.hpp (completeness of the table above) -------

std::vector<std::string> check_header_listed(const std::string& header, const Contract& c) {
  std::vector<std::string> problems;
  static const std::regex int_constant(R"(inline\s+constexpr\s+int\s+(k[A-Za-z0-9_]+)\s*=)");
  for (auto it = std::sregex_iterator(header.begin(), header.end(), int_constant); it != std::sregex_iterator(); ++it) {
    const std::string name = (*it)[1];
    if (kNotContractRegisters.count(name) || c.find_register(name) || c.find_code(name)) continue;
    problems.push_back("register_map.hpp defines regs::" + name + ", which this test's contract table lacks");
  }
  static const std::regex enum_block(R"(enum\s+class\s+(\w+)\s*:\s*std::int32_t\s*\{([^}]*)\})");
  static const std::regex enum_entry(R"((?:^|\n)\s*([a-z_][a-z0-9_]*)\s*=\s*-?[0-9]+\s*,)");
  int enums = 0;
  for (auto it = std::sregex_iterator(header.begin(), header.end(), enum_block); it != std::sregex_iterator(); ++it) {
    ++enums;
    const std::string enum_name = (*it)[1];
    const std::string body = (*it)[2];
    for (auto e = std::sregex_iterator(body.begin(), body.end(), enum_entry); e != std::sregex_iterator(); ++e) {
      const std::string name = enum_name + "::" + (*e)[1].str();
      if (!c.find_code(name)) {
        problems.push_back("register_map.hpp defines regs::" + name + ", which this test's contract table lacks");
      }
    }
  }
  if (enums != 4) problems.push_back("expected 4 enums in register_map.hpp, found " + std::to_string(enums));
  return problems;
}

// ---- tests ---------------------------------------------------------------------

TEST(RegisterMap, RangesAreTheOnesUrReservesForExternalClients) {
  EXPECT_EQ(regs::kRtdeFirstRegister, 24);
  EXPECT_EQ(regs::kRtdeLastRegister, 47);
  EXPECT_EQ(regs::kMbFirstRegister, 128);
  EXPECT_EQ(regs::kMbLastRegister, 255);
}

TEST(RegisterMap, NumbersAreInRangeAndUniquePerKind) {
  const auto problems = check_layout(header_contract());
  EXPECT_TRUE(problems.empty()) << join(problems);
}

TEST(RegisterMap, LayoutCheckCatchesOverlapAndRange) {
  Contract c = header_contract();
  for (auto& r : c.registers) {
    if (r.name == "kInSpeed") r.number = 29;  // inside the pose block 24..29
    if (r.name == "kMbErrorCode") r.number = 256;
  }
  const auto problems = check_layout(c);
  EXPECT_TRUE(mentions(problems, "regs::kInPoseFirst (24, width 6) and regs::kInSpeed (29, width 1) overlap"))
      << join(problems);
  EXPECT_TRUE(mentions(problems, "regs::kMbErrorCode occupies 256..256, outside the Modbus GP range 128..255"))
      << join(problems);
}

TEST(RegisterMap, HeaderHasNoConstantMissingFromTheTestTable) {
  const auto problems = check_header_listed(read_text("include/softpick/arm/register_map.hpp"), header_contract());
  EXPECT_TRUE(problems.empty()) << join(problems);
}

TEST(RegisterMap, HeaderCompletenessCheckCatchesANewConstant) {
  std::string header = read_text("include/softpick/arm/register_map.hpp");
  header += "\ninline constexpr int kInGripperCommand = 28;\n";
  header += "enum class Extra : std::int32_t {\n  foo = 7,\n};\n";
  const auto problems = check_header_listed(header, header_contract());
  EXPECT_TRUE(mentions(problems, "regs::kInGripperCommand")) << join(problems);
  EXPECT_TRUE(mentions(problems, "regs::Extra::foo")) << join(problems);
}

TEST(RegisterMap, ScriptMatchesHeader) {
  const auto problems = check_script(read_text("firmware/softpick.script"), header_contract());
  EXPECT_TRUE(problems.empty()) << join(problems);
}

TEST(RegisterMap, ScriptContractLineEqualsContractVersion) {
  const std::string script = read_text("firmware/softpick.script");
  EXPECT_NE(script.find("# softpick-contract: " + std::to_string(regs::kContractVersion) + "\n"), std::string::npos);
  EXPECT_NE(script.find("global CONTRACT_VERSION = " + std::to_string(regs::kContractVersion) +
                        "  # regs::kContractVersion\n"),
            std::string::npos);
}

TEST(RegisterMap, ScriptEditedAloneIsCaught) {
  const std::string script = read_text("firmware/softpick.script");
  const Contract c = header_contract();
  auto edited = [&](const std::string& from, const std::string& to) {
    std::string s = script;
    const auto at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) s.replace(at, from.size(), to);
    return check_script(s, c);
  };
  EXPECT_TRUE(mentions(edited("= 30  # regs::kInSpeed", "= 32  # regs::kInSpeed"),
                       "REG_IN_SPEED = 32 but regs::kInSpeed = 30"));
  EXPECT_TRUE(mentions(edited("  global REG_MB_ERROR_CODE = 163  # regs::kMbErrorCode\n", ""),
                       "regs::kMbErrorCode does not appear"));
  EXPECT_TRUE(mentions(edited("= 4  # regs::ProgramState::watchdog", "= 5  # regs::ProgramState::watchdog"),
                       "STATE_WATCHDOG = 5"));
  const std::string v = std::to_string(regs::kContractVersion);
  const std::string other = std::to_string(regs::kContractVersion + 1);
  EXPECT_TRUE(mentions(edited("# softpick-contract: " + v, "# softpick-contract: 2"), "softpick-contract 2"));
  EXPECT_TRUE(mentions(edited("global CONTRACT_VERSION = " + v, "global CONTRACT_VERSION = " + other),
                       "CONTRACT_VERSION = " + other));
  EXPECT_TRUE(mentions(edited("  # regs::kInHeartbeat", ""), "REG_IN_HEARTBEAT is a register without"));
  EXPECT_TRUE(mentions(edited("read_port_register(mb_reg)", "read_port_register(129)"), "literal register number"));
  EXPECT_TRUE(mentions(
      edited("read_cmd_int(REG_IN_SEQUENCE, REG_MB_SEQUENCE)", "read_cmd_int(REG_IN_SEQUENCE, REG_MB_HEARTBEAT)"),
      "pairs regs::kInSequence with regs::kMbHeartbeat"));
  EXPECT_TRUE(mentions(edited("read_cmd_float(REG_IN_SPEED, REG_MB_SPEED)", "read_cmd_int(REG_IN_SPEED, REG_MB_SPEED)"),
                       "wrong register kinds"));
  EXPECT_TRUE(
      mentions(edited("global REG_OUT_ERROR_CODE = 27", "global REG_IN_ERROR_CODE = 27"), "its prefix says otherwise"));
}

TEST(RegisterMap, ReadmeTableMatchesHeader) {
  const auto problems = check_readme(read_text("firmware/README.md"), header_contract());
  EXPECT_TRUE(problems.empty()) << join(problems);
}

TEST(RegisterMap, ReadmeEditedAloneIsCaught) {
  const std::string readme = read_text("firmware/README.md");
  const Contract c = header_contract();
  auto edited = [&](const std::string& from, const std::string& to) {
    std::string s = readme;
    const auto at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) s.replace(at, from.size(), to);
    return check_readme(s, c);
  };
  EXPECT_TRUE(mentions(edited("| input double | 30 |", "| input double | 33 |"), "regs::kInSpeed is listed as 33"));
  EXPECT_TRUE(mentions(edited("| Modbus GP | 131–142 |", "| Modbus GP | 131–141 |"),
                       "regs::kMbPoseFirst is listed as 131–141"));
  EXPECT_TRUE(mentions(edited("| input int | 27 |", "| output int | 27 |"), "kind 'output int'"));
  EXPECT_TRUE(mentions(edited("| 4 | `regs::CommandCode::servo_linear` |", "| 5 | `regs::CommandCode::servo_linear` |"),
                       "regs::CommandCode::servo_linear is listed as 5"));
  const std::string v = std::to_string(regs::kContractVersion);
  const std::string other = std::to_string(regs::kContractVersion + 1);
  EXPECT_TRUE(mentions(edited("Contract version: **" + v + "**", "Contract version: **" + other + "**"),
                       "contract version " + other));
  EXPECT_TRUE(
      mentions(edited("`regs::kOutErrorCode` |", "`regs::kOutErrorCodes` |"), "regs::kOutErrorCode has 0 rows"));
}

// Editing only the header (simulated by a contract with one number changed)
// breaks both the script and the README check.
TEST(RegisterMap, HeaderEditedAloneIsCaught) {
  Contract c = header_contract();
  for (auto& r : c.registers)
    if (r.name == "kMbHeartbeat") r.number = 150;
  const std::string v = std::to_string(regs::kContractVersion);
  const std::string other = std::to_string(regs::kContractVersion + 1);
  for (auto& code : c.codes)
    if (code.name == "kContractVersion") code.value = regs::kContractVersion + 1;
  const auto script = check_script(read_text("firmware/softpick.script"), c);
  EXPECT_TRUE(mentions(script, "REG_MB_HEARTBEAT = 130 but regs::kMbHeartbeat = 150")) << join(script);
  EXPECT_TRUE(mentions(script, "softpick-contract " + v + " but regs::kContractVersion = " + other)) << join(script);
  const auto readme = check_readme(read_text("firmware/README.md"), c);
  EXPECT_TRUE(mentions(readme, "regs::kMbHeartbeat is listed as 130 but is 150")) << join(readme);
  EXPECT_TRUE(mentions(readme, "contract version " + v + " but regs::kContractVersion = " + other)) << join(readme);
}

}  // namespace
}  // namespace softpick
