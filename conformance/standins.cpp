// The stand-ins: see standins.h and the comment at the top of harness.cpp.
#include "standins.h"

#include <behaviortree_cpp/control_node.h>
#include <behaviortree_cpp/decorator_node.h>

#include <memory>
#include <stdexcept>

namespace conformance
{

RunState* g_run = nullptr;

namespace
{


// The outcome of a node instance's next completion, from its pattern.
class Outcomes
{
public:
  bool next(const std::string& id)
  {
    if(!g_run || !g_run->spec)
      return true;
    auto it = g_run->spec->patterns.find(id);
    if(it == g_run->spec->patterns.end() || it->second.empty())
      return true;
    const std::string& pattern = it->second;
    const char c = pattern[count_++ % pattern.size()];
    return c == 'S';
  }

private:
  size_t count_ = 0;
};

// -- ports as BT.CPP reads and writes them -----------------------------------------------

const BT::NodeConfig& cfg(const BT::TreeNode& node)
{
  return node.config();
}

template <typename T>
void readTyped(BT::TreeNode& node, const std::string& name)
{
  auto value = node.getInput<T>(name);
  if(!value)
  {
    throw BT::RuntimeError("[", node.fullPath(), "] input port [", name, "]: ", value.error());
  }
}

template <typename T>
void writeTyped(BT::TreeNode& node, const std::string& name, const T& value)
{
  auto done = node.setOutput<T>(name, value);
  if(!done)
  {
    throw BT::RuntimeError("[", node.fullPath(), "] output port [", name, "]: ", done.error());
  }
}

void readUntyped(BT::TreeNode& node, const std::string& name, const std::string& remap)
{
  auto key = BT::TreeNode::getRemappedKey(name, remap);
  if(!key)
    return;  // a literal: nothing to convert
  auto entry = cfg(node).blackboard->getEntry(std::string(key.value()));
  if(!entry || entry->value.empty())
  {
    throw BT::RuntimeError("[", node.fullPath(), "] input port [", name,
                           "]: blackboard entry [", std::string(key.value()),
                           "] has not been written");
  }
}

bool isWritten(const BT::TreeNode& node, const std::string& remap)
{
  BT::StringView stripped;
  if(!BT::TreeNode::isBlackboardPointer(remap, &stripped))
    return true;
  auto entry = cfg(node).blackboard->getEntry(std::string(stripped));
  return entry && !entry->value.empty();
}

// Read every input port the tree binds (written in the XML or by a model default).
void readInputs(BT::TreeNode& node, const std::vector<ModelPort>& ports)
{
  for(const auto& port : ports)
  {
    if(port.direction == BT::PortDirection::OUTPUT)
      continue;
    auto it = cfg(node).input_ports.find(port.name);
    if(it == cfg(node).input_ports.end())
      continue;  // unbound optional port
    if(port.has_default && it->second == port.default_value && !isWritten(node, it->second))
      continue;  // an optional port defaulting to an entry nobody wrote: the node's fallback
    switch(port.type)
    {
      case PortType::Any:
        readUntyped(node, port.name, it->second);
        break;
      case PortType::Int:
        readTyped<int>(node, port.name);
        break;
      case PortType::Unsigned:
        readTyped<unsigned>(node, port.name);
        break;
      case PortType::Long:
        readTyped<long>(node, port.name);
        break;
      case PortType::UnsignedLong:
        readTyped<unsigned long>(node, port.name);
        break;
      case PortType::Double:
        readTyped<double>(node, port.name);
        break;
      case PortType::Float:
        readTyped<float>(node, port.name);
        break;
      case PortType::Bool:
        readTyped<bool>(node, port.name);
        break;
      case PortType::String:
        readTyped<std::string>(node, port.name);
        break;
    }
  }
}

// Write every bound output port: a value of its type (a string for untyped ports).
void writeOutputs(BT::TreeNode& node, const std::vector<ModelPort>& ports)
{
  for(const auto& port : ports)
  {
    if(port.direction == BT::PortDirection::INPUT)
      continue;
    if(cfg(node).output_ports.count(port.name) == 0)
      continue;  // unbound optional port
    switch(port.type)
    {
      case PortType::Any:
      case PortType::String:
        writeTyped<std::string>(node, port.name, "written by " + node.registrationName());
        break;
      case PortType::Int:
        writeTyped<int>(node, port.name, 1);
        break;
      case PortType::Unsigned:
        writeTyped<unsigned>(node, port.name, 1u);
        break;
      case PortType::Long:
        writeTyped<long>(node, port.name, 1L);
        break;
      case PortType::UnsignedLong:
        writeTyped<unsigned long>(node, port.name, 1UL);
        break;
      case PortType::Double:
        writeTyped<double>(node, port.name, 0.5);
        break;
      case PortType::Float:
        writeTyped<float>(node, port.name, 0.5f);
        break;
      case PortType::Bool:
        writeTyped<bool>(node, port.name, true);
        break;
    }
  }
}

BT::NodeStatus finish(BT::TreeNode& node, const std::vector<ModelPort>& ports, Outcomes& outcomes)
{
  readInputs(node, ports);
  if(!outcomes.next(node.registrationName()))
  {
    return BT::NodeStatus::FAILURE;
  }
  writeOutputs(node, ports);
  if(g_run)
    g_run->completed[node.registrationName()]++;
  return BT::NodeStatus::SUCCESS;
}

// -- stand-ins ---------------------------------------------------------------------------

class StandInAction : public BT::StatefulActionNode
{
public:
  StandInAction(const std::string& name, const BT::NodeConfig& config,
                const std::vector<ModelPort>* ports)
    : BT::StatefulActionNode(name, config), ports_(ports)
  {}

  BT::NodeStatus onStart() override
  {
    readInputs(*this, *ports_);
    return BT::NodeStatus::RUNNING;
  }
  BT::NodeStatus onRunning() override
  {
    return finish(*this, *ports_, outcomes_);
  }
  void onHalted() override
  {}

private:
  const std::vector<ModelPort>* ports_;
  Outcomes outcomes_;
};

class StandInCondition : public BT::ConditionNode
{
public:
  StandInCondition(const std::string& name, const BT::NodeConfig& config,
                   const std::vector<ModelPort>* ports)
    : BT::ConditionNode(name, config), ports_(ports)
  {}

  BT::NodeStatus tick() override
  {
    return finish(*this, *ports_, outcomes_);
  }

private:
  const std::vector<ModelPort>* ports_;
  Outcomes outcomes_;
};

int intPort(BT::TreeNode& node, const std::string& name)
{
  auto value = node.getInput<int>(name);
  if(!value)
  {
    throw BT::RuntimeError("[", node.fullPath(), "] input port [", name, "]: ", value.error());
  }
  return value.value();
}

void expectChildren(const BT::ControlNode& node, size_t lo, size_t hi)
{
  const size_t n = node.childrenCount();
  if(n < lo || n > hi)
  {
    throw BT::RuntimeError("[", node.fullPath(), "] ", node.registrationName(), " has ",
                           std::to_string(n), " children");
  }
}

// Nav2's RecoveryNode, as digsite runs it: main child; on failure the recovery child, then
// the main child again, at most number_of_retries times; a failed recovery fails the node.
class RecoveryStandIn : public BT::ControlNode
{
public:
  RecoveryStandIn(const std::string& name, const BT::NodeConfig& config)
    : BT::ControlNode(name, config)
  {}

  BT::NodeStatus tick() override
  {
    expectChildren(*this, 2, 2);
    const int retries = intPort(*this, "number_of_retries");
    setStatus(BT::NodeStatus::RUNNING);
    while(true)
    {
      if(!in_recovery_)
      {
        const auto status = children_nodes_[0]->executeTick();
        if(status == BT::NodeStatus::RUNNING)
          return status;
        if(status == BT::NodeStatus::SUCCESS)
          return done(status);
        haltChild(0);
        if(retries_ >= retries)
          return done(BT::NodeStatus::FAILURE);
        in_recovery_ = true;
      }
      const auto status = children_nodes_[1]->executeTick();
      if(status == BT::NodeStatus::RUNNING)
        return status;
      if(status == BT::NodeStatus::FAILURE)
        return done(status);
      haltChild(1);
      retries_++;
      in_recovery_ = false;
    }
  }
  void halt() override
  {
    retries_ = 0;
    in_recovery_ = false;
    ControlNode::halt();
  }

private:
  BT::NodeStatus done(BT::NodeStatus status)
  {
    resetChildren();
    retries_ = 0;
    in_recovery_ = false;
    return status;
  }
  int retries_ = 0;
  bool in_recovery_ = false;
};

// digsite's PauseUnless: conditions..., work. While every condition holds, tick the work;
// otherwise leave the work paused (RUNNING, not ticked); more than max_pauses pauses fail.
class PauseUnlessStandIn : public BT::ControlNode
{
public:
  PauseUnlessStandIn(const std::string& name, const BT::NodeConfig& config)
    : BT::ControlNode(name, config)
  {}

  BT::NodeStatus tick() override
  {
    expectChildren(*this, 2, 1000);
    const int max_pauses = intPort(*this, "max_pauses");
    intPort(*this, "max_pause_msec");  // read and typed; the stand-ins never pause for long
    setStatus(BT::NodeStatus::RUNNING);
    const size_t work = childrenCount() - 1;
    for(size_t i = 0; i < work; i++)
    {
      const auto status = children_nodes_[i]->executeTick();
      if(status != BT::NodeStatus::SUCCESS)
      {
        if(!paused_)
        {
          paused_ = true;
          pauses_++;
          if(max_pauses >= 0 && pauses_ > max_pauses)
            return done(BT::NodeStatus::FAILURE);
        }
        return BT::NodeStatus::RUNNING;
      }
    }
    paused_ = false;
    const auto status = children_nodes_[work]->executeTick();
    return status == BT::NodeStatus::RUNNING ? status : done(status);
  }
  void halt() override
  {
    pauses_ = 0;
    paused_ = false;
    ControlNode::halt();
  }

private:
  BT::NodeStatus done(BT::NodeStatus status)
  {
    resetChildren();
    pauses_ = 0;
    paused_ = false;
    return status;
  }
  int pauses_ = 0;
  bool paused_ = false;
};

// digsite's RepeatUntil: condition, body. SUCCESS once the condition holds; else run the body
// and check again, at most max_cycles bodies (-1: any); the next body starts on the next tick.
class RepeatUntilStandIn : public BT::ControlNode
{
public:
  RepeatUntilStandIn(const std::string& name, const BT::NodeConfig& config)
    : BT::ControlNode(name, config)
  {}

  BT::NodeStatus tick() override
  {
    expectChildren(*this, 2, 2);
    const int max_cycles = intPort(*this, "max_cycles");
    setStatus(BT::NodeStatus::RUNNING);
    if(!in_body_)
    {
      auto status = check(max_cycles);
      if(status != BT::NodeStatus::IDLE)
        return status;
    }
    const auto status = children_nodes_[1]->executeTick();
    if(status == BT::NodeStatus::RUNNING)
      return status;
    if(status == BT::NodeStatus::FAILURE)
      return done(status);
    haltChild(1);
    cycles_++;
    in_body_ = false;
    const auto after = check(max_cycles);
    return after != BT::NodeStatus::IDLE ? after : BT::NodeStatus::RUNNING;
  }
  void halt() override
  {
    cycles_ = 0;
    in_body_ = false;
    ControlNode::halt();
  }

private:
  // SUCCESS/FAILURE/RUNNING to return now, or IDLE: go on with the body.
  BT::NodeStatus check(int max_cycles)
  {
    const auto status = children_nodes_[0]->executeTick();
    if(status == BT::NodeStatus::RUNNING)
      return status;
    haltChild(0);
    if(status != BT::NodeStatus::FAILURE)
      return done(status);
    if(max_cycles >= 0 && cycles_ >= max_cycles)
      return done(BT::NodeStatus::FAILURE);
    in_body_ = true;
    return BT::NodeStatus::IDLE;
  }
  BT::NodeStatus done(BT::NodeStatus status)
  {
    resetChildren();
    cycles_ = 0;
    in_body_ = false;
    return status;
  }
  int cycles_ = 0;
  bool in_body_ = false;
};

// Any other Control of the model: a Sequence (with memory).
class SequenceStandIn : public BT::ControlNode
{
public:
  SequenceStandIn(const std::string& name, const BT::NodeConfig& config,
                  const std::vector<ModelPort>* ports)
    : BT::ControlNode(name, config), ports_(ports)
  {}

  BT::NodeStatus tick() override
  {
    readInputs(*this, *ports_);
    setStatus(BT::NodeStatus::RUNNING);
    while(current_ < childrenCount())
    {
      const auto status = children_nodes_[current_]->executeTick();
      if(status == BT::NodeStatus::RUNNING)
        return status;
      if(status == BT::NodeStatus::FAILURE)
      {
        resetChildren();
        current_ = 0;
        return status;
      }
      current_++;
    }
    resetChildren();
    current_ = 0;
    return BT::NodeStatus::SUCCESS;
  }
  void halt() override
  {
    current_ = 0;
    ControlNode::halt();
  }

private:
  const std::vector<ModelPort>* ports_;
  size_t current_ = 0;
};

// Any Decorator of the model: the child's status.
class PassThroughStandIn : public BT::DecoratorNode
{
public:
  PassThroughStandIn(const std::string& name, const BT::NodeConfig& config,
                     const std::vector<ModelPort>* ports)
    : BT::DecoratorNode(name, config), ports_(ports)
  {}

  BT::NodeStatus tick() override
  {
    readInputs(*this, *ports_);
    setStatus(BT::NodeStatus::RUNNING);
    const auto status = child()->executeTick();
    if(status != BT::NodeStatus::RUNNING)
      resetChild();
    return status;
  }

private:
  const std::vector<ModelPort>* ports_;
};

}  // namespace

void registerModel(BT::BehaviorTreeFactory& factory, const std::vector<ModelNode>& nodes)
{
  for(const auto& node : nodes)
  {
    if(factory.builtinNodes().count(node.id))
    {
      throw std::runtime_error("the model declares [" + node.id +
                               "], a builtin node of BehaviorTree.CPP " DIGSITE_BTCPP_VERSION);
    }
    BT::TreeNodeManifest manifest;
    manifest.type = node.kind;
    manifest.registration_ID = node.id;
    for(const auto& port : node.ports)
    {
      manifest.ports.insert({ port.name, portInfo(port) });
    }
    const std::vector<ModelPort>* ports = &node.ports;
    BT::NodeBuilder builder;
    const std::string& id = node.id;
    switch(node.kind)
    {
      case BT::NodeType::ACTION:
        builder = [ports](const std::string& name, const BT::NodeConfig& config) {
          return std::make_unique<StandInAction>(name, config, ports);
        };
        break;
      case BT::NodeType::CONDITION:
        builder = [ports](const std::string& name, const BT::NodeConfig& config) {
          return std::make_unique<StandInCondition>(name, config, ports);
        };
        break;
      case BT::NodeType::CONTROL:
        if(id == "RecoveryNode")
          builder = [](const std::string& name, const BT::NodeConfig& config) {
            return std::make_unique<RecoveryStandIn>(name, config);
          };
        else if(id == "PauseUnless")
          builder = [](const std::string& name, const BT::NodeConfig& config) {
            return std::make_unique<PauseUnlessStandIn>(name, config);
          };
        else if(id == "RepeatUntil")
          builder = [](const std::string& name, const BT::NodeConfig& config) {
            return std::make_unique<RepeatUntilStandIn>(name, config);
          };
        else
          builder = [ports](const std::string& name, const BT::NodeConfig& config) {
            return std::make_unique<SequenceStandIn>(name, config, ports);
          };
        break;
      default:
        builder = [ports](const std::string& name, const BT::NodeConfig& config) {
          return std::make_unique<PassThroughStandIn>(name, config, ports);
        };
    }
    factory.registerBuilder(manifest, builder);
  }
}


}  // namespace conformance
