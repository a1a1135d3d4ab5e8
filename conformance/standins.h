// Stand-ins for the nodes of the model, registered in a BT.CPP factory, and what a run scripts.
#pragma once

#include "model.h"

#include <behaviortree_cpp/bt_factory.h>

#include <map>
#include <string>
#include <vector>

namespace conformance
{

// -- what a run scripts and counts -------------------------------------------------------

struct RunSpec
{
  std::string name;
  std::map<std::string, std::string> patterns;  // node ID -> "SSF" ...
};

struct RunState
{
  const RunSpec* spec = nullptr;
  std::map<std::string, int> completed;  // successful completions per node ID
};

// The run being ticked (the harness is single-threaded); null: every stand-in succeeds.
extern RunState* g_run;

// Register a stand-in for every node of the model (a builtin ID is an error). The model must
// outlive the factory: the stand-ins keep pointers to their ports.
void registerModel(BT::BehaviorTreeFactory& factory, const std::vector<ModelNode>& nodes);

}  // namespace conformance
