// hmi execute: plays a saved trajectory on a machine box.
//
//   hmi execute --machinebox HOST:PORT [--client-id NAME] [--timeout-s S] [--quiet] traj.json
//
// traj.json is what `hmi plan --json` prints or `--out` writes (its "trajectory" object: joint
// names, cycle_s, points with time_from_start_s, positions and velocities), or that trajectory
// object alone. The box validates it entirely before anything moves; progress goes to stderr.
//
// Exit codes: 0 executed to its end; 1 refused or aborted by the box (its message printed), the
// box unreachable, or a plan file whose plan failed; 2 bad usage or a file that cannot be read.
#pragma once

#include <string>
#include <vector>

namespace vrc::hmi {

int Execute(const std::vector<std::string>& args);

}  // namespace vrc::hmi
