#pragma once
// The states of the picking cell and the only transitions between them. Every
// transition the cell makes goes through CellStateMachine::go(), which logs it
// with its reason and refuses (std::logic_error: a bug, never a runtime
// condition) any transition not in the table.
//
//   INIT ──► DETECT ──► BACK_PROJECT ──► PLAN ──► GRASP ──► PLACE ──► DETECT …
//     any working state ──► RECOVER ──► DETECT          (fault with a safe recovery)
//     any working state ──► FAULT ──► STOPPING ──► STOPPED  (no safe recovery)
//     any state ──► STOPPING                             (operator stop, limits reached)
#include <functional>
#include <string>
#include <vector>

namespace softpick {

enum class CellState { init, detect, back_project, plan, grasp, place, recover, fault, stopping, stopped };
const char* to_string(CellState s) noexcept;

/// Whether `from → to` is a legal transition.
bool is_legal_transition(CellState from, CellState to) noexcept;

struct CellTransition {
  CellState from = CellState::init;
  CellState to = CellState::init;
  std::string reason;
  double robot_time_s = 0;
};

class CellStateMachine {
 public:
  using Observer = std::function<void(const CellTransition&)>;
  CellStateMachine() = default;
  CellState state() const noexcept { return state_; }
  /// Moves to `to`, logging "from → to: reason". Throws std::logic_error on an illegal transition.
  void go(CellState to, const std::string& reason, double robot_time_s = 0);
  const std::vector<CellTransition>& history() const noexcept { return history_; }
  void set_observer(Observer observer) { observer_ = std::move(observer); }

 private:
  CellState state_ = CellState::init;
  std::vector<CellTransition> history_;
  Observer observer_;
};

}  // namespace softpick
