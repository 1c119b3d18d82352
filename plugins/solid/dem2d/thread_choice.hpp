#pragma once
// `threads = auto` in dem2d: when the loops use the team and when one thread. The results do not
// depend on the count (docs/performance.md, "Threads"), so it may follow the machine; this class
// is only the schedule, fed with the solid's own accumulated time, so that the suite can drive
// it with a made-up clock.
//
// The first kFirstTrial steps use the count the constructor was given (the team on free CPUs,
// its shares converging; one thread where other processes hold the CPUs). Then every kRetrial
// steps a trial: kSettle + kTrial steps with one thread (the last kTrial timed), then the same
// with the team, and the faster one is kept. One thread goes first so that the team's trial can
// stop early: once the team's timed steps have taken longer than one thread's (or its settling
// steps kSettleLimit times one thread's whole phase), it has lost, and the rest of its trial is
// skipped. A team whose threads wait for cores held by other processes can be many times slower
// than one thread (3x measured beside two other runs on the 2-core machine), so this bounds a
// trial's cost to about 3.4x the one-thread cost of its 576 steps, whatever the team's.
#include <algorithm>
#include <string_view>

namespace liquefy {

class ThreadChoice {
 public:
  static constexpr long kFirstTrial = 1024;                       // 16 rebalances of the team
  static constexpr long kSettle = 320, kTrial = 256, kRetrial = 50000;  // settle: 5 rebalances
  static constexpr long kPhase = kSettle + kTrial;                // one candidate's steps
  // The team's settling may take this many times one thread's whole phase before it has lost
  // (settling is slower than the settled team: its shares still converge; by arithmetic, a team
  // split 50/50 over cores of which one runs at 45 % of the other's speed takes 1.6x the time of
  // its balanced split).
  static constexpr double kSettleLimit = 2.0;

  // team: the team's size (>= 1; 1 makes the schedule a no-op); start_team: whether the first
  // kFirstTrial steps use the team
  ThreadChoice(int team, bool start_team) : team_(std::max(1, team)), nt_(start_team ? team_ : 1) {}

  // Called before each step with the solid's own time so far [s]; returns the threads to use.
  int before_step(double now) {
    if (team_ == 1) return nt_;
    const long step = step_++;
    if (step < kFirstTrial) return nt_;
    const long s = (step - kFirstTrial) % kRetrial;
    if (s == 0) {
      nt_ = 1;
      single_start_ = now;
      deciding_ = true;
    } else if (!deciding_) {
      return nt_;
    } else if (s < kPhase) {  // one thread
      if (s == kSettle) mark_ = now;
    } else if (s == kPhase) {
      single_trial_ = now - mark_;
      single_phase_ = now - single_start_;
      nt_ = team_;
      team_start_ = now;
    } else if (s <= kPhase + kSettle) {  // the team settling (its shares converge)
      if (now - team_start_ > kSettleLimit * single_phase_) lose();
      else if (s == kPhase + kSettle) mark_ = now;
    } else if (s < 2 * kPhase) {  // the team timed: lost once it has spent one thread's time
      if (now - mark_ > single_trial_) lose();
    } else {
      nt_ = now - mark_ < single_trial_ ? team_ : 1;
      deciding_ = false;
    }
    return nt_;
  }

  int threads() const { return nt_; }
  // Steps after which the count no longer changes until the next trial (the first trial's end):
  // the cost of a step before it is not that of the run (check's calibration skips them).
  long settling_steps() const { return team_ > 1 ? kFirstTrial + 2 * kPhase : 0; }
  // Trials the team lost before their end (for the suite).
  long trials_cut_short() const { return cut_short_; }

 private:
  int team_;
  int nt_;
  long step_ = 0;
  bool deciding_ = false;
  double single_start_ = 0, mark_ = 0, single_trial_ = 0, single_phase_ = 0, team_start_ = 0;
  long cut_short_ = 0;

  void lose() {
    nt_ = 1;
    deciding_ = false;
    ++cut_short_;
  }
};

// The runnable threads /proc/stat's text names (`procs_running N`, which counts the reader
// itself); -1 when the line is missing or malformed.
inline int procs_running(std::string_view stat) {
  constexpr std::string_view key = "procs_running ";
  for (std::size_t at = 0; at < stat.size();) {
    const std::size_t end = std::min(stat.find('\n', at), stat.size());
    const std::string_view line = stat.substr(at, end - at);
    if (line.substr(0, key.size()) == key) {
      int n = 0;
      std::size_t k = key.size();
      if (k == line.size()) return -1;
      for (; k < line.size(); ++k) {
        if (line[k] < '0' || line[k] > '9' || n > 1000000) return -1;
        n = 10 * n + (line[k] - '0');
      }
      return n;
    }
    at = end + 1;
  }
  return -1;
}

// Whether `auto` starts with its team of `team` threads: only when the host's online CPUs,
// less the threads other than the caller that are runnable now (procs_running - 1), leave the
// team a CPU each. Host-wide on both sides: a process confined to some CPUs (Slurm, taskset)
// whose CPUs are idle while the others are busy still finds them free. An unknown count
// (procs_running < 0) counts as free.
inline bool start_with_team(int host_cpus, int procs_running_now, int team) {
  if (procs_running_now < 0) return true;
  return host_cpus - std::max(0, procs_running_now - 1) >= team;
}

}  // namespace liquefy
